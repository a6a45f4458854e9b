//! The footage module's image decoders on any bytes, chosen by the file's magic number: PNG,
//! JPEG or OpenEXR (anything else is tried as each in turn).
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let names: &[&str] = match data {
        [0x89, b'P', b'N', b'G', ..] => &["input.png"],
        [0xff, 0xd8, ..] => &["input.jpg"],
        [0x76, 0x2f, 0x31, 0x01, ..] => &["input.exr"],
        _ => &["input.png", "input.jpg", "input.exr"],
    };
    for name in names {
        let _ = windcap::footage::read_image(&common::scratch(name, data));
    }
});

//! Footage: every input form reads the same frames back; bad input gives clear errors.

use std::path::Path;

use windcap::ErrorKind;
use windcap::footage::{Clip, FieldOrder, FrameRange, OpenOptions, SampleDepth, write_exr, write_png};

use crate::common::{ffmpeg, small_frames, stderr, windcap_with_path, write_png_sequence};

fn open(spec: &Path) -> windcap::Result<Clip> {
    Clip::open(spec, &OpenOptions::default())
}

#[test]
fn png_sequence_reads_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let frames = small_frames(5);
    write_png_sequence(dir.path(), "plate", 1001, &frames);
    let clip = open(dir.path()).unwrap();
    let info = clip.info();
    assert_eq!((info.width, info.height, info.frame_count, info.first_frame), (96, 72, 5, 1001));
    assert_eq!(info.fps, 25.0);
    assert_eq!(info.depth, SampleDepth::U8);
    let read = clip.read_all().unwrap();
    for (a, b) in read.iter().zip(&frames) {
        assert_eq!(a.rgb, b.rgb);
    }
    assert_eq!(read[2].name, "plate.1003");
}

#[test]
fn exr_and_16_bit_png_read_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let frames = small_frames(3);
    let exr_dir = dir.path().join("exr");
    let png16_dir = dir.path().join("png16");
    std::fs::create_dir_all(&exr_dir).unwrap();
    std::fs::create_dir_all(&png16_dir).unwrap();
    for (i, f) in frames.iter().enumerate() {
        // Values beyond [0, 1], as linear EXR plates have, must survive.
        let hdr: Vec<f32> = f.rgb.iter().map(|v| v * 3.5 - 0.25).collect();
        write_exr(&exr_dir.join(format!("plate.{i:04}.exr")), f.width, f.height, &hdr).unwrap();
        write_png(&png16_dir.join(format!("plate.{i:04}.png")), f.width, f.height, &f.rgb, SampleDepth::U16).unwrap();
    }
    let exr = open(&exr_dir.join("plate.%04d.exr")).unwrap();
    assert_eq!(exr.info().depth, SampleDepth::F32);
    for (a, b) in exr.read_all().unwrap().iter().zip(&frames) {
        let hdr: Vec<f32> = b.rgb.iter().map(|v| v * 3.5 - 0.25).collect();
        assert_eq!(a.rgb, hdr);
    }
    let png16 = open(&png16_dir).unwrap();
    assert_eq!(png16.info().depth, SampleDepth::U16);
    for (a, b) in png16.read_all().unwrap().iter().zip(&frames) {
        let max = a.rgb.iter().zip(&b.rgb).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(max <= 0.5 / 65535.0 + 1e-7, "16-bit round trip off by {max}");
    }
}

#[test]
fn mp4_through_ffmpeg_reads_back_within_codec_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let frames = small_frames(12);
    write_png_sequence(&dir.path().join("png"), "plate", 0, &frames);
    let video = dir.path().join("clip.mp4");
    let pattern = dir.path().join("png/plate.%04d.png");
    ffmpeg(&[
        "-framerate",
        "24",
        "-i",
        pattern.to_str().unwrap(),
        "-c:v",
        "libx264",
        "-crf",
        "12",
        "-pix_fmt",
        "yuv444p",
        video.to_str().unwrap(),
    ]);
    let clip = open(&video).unwrap();
    let info = clip.info();
    assert_eq!((info.width, info.height, info.frame_count), (96, 72, 12));
    assert_eq!(info.fps, 24.0);
    let read = clip.read_all().unwrap();
    assert_eq!(read.len(), 12);
    for (a, b) in read.iter().zip(&frames) {
        let mean = a.rgb.iter().zip(&b.rgb).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.rgb.len() as f32;
        assert!(mean < 0.02, "frame {} differs from its source by {mean} on average", a.index);
    }
    // A frame range picks frames by number from the video.
    let part =
        Clip::open(&video, &OpenOptions { frames: Some("4-6".parse().unwrap()), ..OpenOptions::default() }).unwrap();
    let part_frames = part.read_all().unwrap();
    assert_eq!(part_frames.len(), 3);
    assert_eq!(part_frames[0].rgb, read[4].rgb);
    assert_eq!(part_frames[2].rgb, read[6].rgb);
}

#[test]
fn directory_is_read_in_natural_order() {
    let dir = tempfile::tempdir().unwrap();
    for n in [10, 2, 1, 33] {
        let v = n as f32 / 100.0;
        write_png(&dir.path().join(format!("f_{n}.png")), 4, 3, &[v; 36], SampleDepth::U8).unwrap();
    }
    std::fs::write(dir.path().join("notes.txt"), "not a frame").unwrap();
    let clip = open(dir.path()).unwrap();
    assert_eq!(clip.frame_names(), ["f_1", "f_2", "f_10", "f_33"]);
    let firsts: Vec<f32> = clip.read_all().unwrap().iter().map(|f| (f.rgb[0] * 100.0).round()).collect();
    assert_eq!(firsts, [1.0, 2.0, 10.0, 33.0]);
}

#[test]
fn frame_range_pattern_selects_frames() {
    let dir = tempfile::tempdir().unwrap();
    let frames = small_frames(6);
    write_png_sequence(dir.path(), "plate", 1001, &frames);
    let range: FrameRange = "1002-1004".parse().unwrap();
    for spec in ["plate.%04d.png", "plate.####.png"] {
        let clip =
            Clip::open(&dir.path().join(spec), &OpenOptions { frames: Some(range), ..OpenOptions::default() }).unwrap();
        assert_eq!((clip.info().frame_count, clip.info().first_frame), (3, 1002));
        let read = clip.read_all().unwrap();
        assert_eq!(read[0].rgb, frames[1].rgb);
        assert_eq!(read[2].rgb, frames[3].rgb);
    }
    // Without a range the pattern takes every matching frame.
    let all = open(&dir.path().join("plate.%04d.png")).unwrap();
    assert_eq!((all.info().frame_count, all.info().first_frame), (6, 1001));
    // A directory takes --frames by the frames' trailing numbers.
    let sub = Clip::open(dir.path(), &OpenOptions { frames: Some(range), ..OpenOptions::default() }).unwrap();
    assert_eq!(sub.frame_names(), ["plate.1002", "plate.1003", "plate.1004"]);
}

#[test]
fn deinterlacing_doubles_frames_and_rate() {
    let dir = tempfile::tempdir().unwrap();
    let frames = small_frames(2);
    write_png_sequence(dir.path(), "plate", 1, &frames);
    let clip =
        Clip::open(dir.path(), &OpenOptions { deinterlace: Some(FieldOrder::Top), ..OpenOptions::default() }).unwrap();
    assert_eq!((clip.info().frame_count, clip.info().fps), (4, 50.0));
    let fields = clip.read_all().unwrap();
    assert_eq!(fields.len(), 4);
    let row = |rgb: &[f32], y: usize| rgb[3 * 96 * y..3 * 96 * (y + 1)].to_vec();
    // The top field keeps even lines, the bottom field odd lines, of the same frame.
    assert_eq!(row(&fields[0].rgb, 10), row(&frames[0].rgb, 10));
    assert_eq!(row(&fields[1].rgb, 11), row(&frames[0].rgb, 11));
    assert_eq!(row(&fields[2].rgb, 10), row(&frames[1].rgb, 10));
    assert_eq!(fields[3].name, "plate.0002_f1");
}

fn assert_invalid(result: windcap::Result<Clip>, mentions: &[&str]) {
    let err = result.expect_err("bad input must be an error");
    // As the command line shows it: options by their flags.
    let text = err.render(windcap::cli::flag);
    for m in mentions {
        assert!(text.contains(m), "error '{text}' should mention '{m}'");
    }
    assert!(matches!(err.kind(), ErrorKind::Invalid | ErrorKind::NotSupported), "{text}");
}

#[test]
fn bad_footage_gives_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    let empty = d.join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert_invalid(open(&empty), &["empty", "no frames"]);

    let gap = d.join("gap");
    let frames = small_frames(3);
    let written = write_png_sequence(&gap, "plate", 1, &frames);
    std::fs::remove_file(&written[1]).unwrap();
    let range = Some("1-3".parse().unwrap());
    assert_invalid(
        Clip::open(&gap.join("plate.%04d.png"), &OpenOptions { frames: range, ..OpenOptions::default() }),
        &["plate.0002.png", "missing"],
    );
    assert_invalid(open(&gap.join("plate.%04d.png")), &["plate.0002.png", "missing"]);

    let sizes = d.join("sizes");
    write_png_sequence(&sizes, "plate", 1, &frames[..2]);
    write_png(&sizes.join("plate.0003.png"), 50, 40, &vec![0.5; 50 * 40 * 3], SampleDepth::U8).unwrap();
    assert_invalid(open(&sizes), &["plate.0003.png", "50x40", "96x72"]);

    let corrupt = d.join("corrupt");
    write_png_sequence(&corrupt, "plate", 1, &frames[..2]);
    std::fs::write(corrupt.join("plate.0003.png"), b"this is not a png at all").unwrap();
    assert_invalid(open(&corrupt), &["plate.0003.png"]);

    // A truncated file passes the header check and fails when its pixels are decoded.
    let truncated = d.join("truncated");
    let paths = write_png_sequence(&truncated, "plate", 1, &frames[..2]);
    let bytes = std::fs::read(&paths[1]).unwrap();
    std::fs::write(&paths[1], &bytes[..bytes.len() / 2]).unwrap();
    let clip = open(&truncated).unwrap();
    let err = clip.read_all().expect_err("a truncated frame is an error");
    assert!(err.to_string().contains("plate.0002.png"), "{err}");

    let exr = d.join("bad.exr");
    std::fs::write(&exr, b"\x76\x2f\x31\x01garbage").unwrap();
    assert_invalid(open(&exr), &["bad.exr"]);

    let unknown = d.join("clip.xyz");
    std::fs::write(&unknown, b"?").unwrap();
    assert_invalid(open(&unknown), &["clip.xyz", "unknown"]);
    assert_invalid(open(&d.join("plate.%04d.tga")), &["unknown image extension"]);
    assert_invalid(open(&d.join("nowhere")), &["no such file"]);

    let broken_video = d.join("broken.mp4");
    std::fs::write(&broken_video, b"not a video").unwrap();
    assert_invalid(open(&broken_video), &["broken.mp4"]);

    let bad_fps = Clip::open(&gap, &OpenOptions { fps: Some(0.0), ..OpenOptions::default() });
    assert_invalid(bad_fps, &["--fps"]);
}

#[test]
fn truncated_video_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let frames = small_frames(20);
    write_png_sequence(&dir.path().join("png"), "plate", 0, &frames);
    let video = dir.path().join("clip.mp4");
    let pattern = dir.path().join("png/plate.%04d.png");
    // ffmpeg writes the mp4 index at the end of the file, so cutting the end loses it.
    ffmpeg(&["-i", pattern.to_str().unwrap(), "-c:v", "libx264", video.to_str().unwrap()]);
    let bytes = std::fs::read(&video).unwrap();
    std::fs::write(&video, &bytes[..bytes.len() * 2 / 3]).unwrap();
    assert_invalid(open(&video), &["clip.mp4", "not a readable video"]);
}

#[test]
fn missing_ffmpeg_says_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("clip.mp4");
    std::fs::write(&video, b"whatever").unwrap();
    let empty_path = dir.path().join("bin");
    std::fs::create_dir(&empty_path).unwrap();
    let out = windcap_with_path(
        &["mask", video.to_str().unwrap(), "--background", "median", "--out", dir.path().join("o").to_str().unwrap()],
        Some(&empty_path),
    );
    assert_eq!(out.status.code(), Some(4), "{}", stderr(&out));
    let text = stderr(&out);
    assert!(text.contains("ffprobe") && text.contains("apt-get install ffmpeg"), "{text}");
}

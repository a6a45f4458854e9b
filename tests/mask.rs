//! Background model: masks agree with the synthetic ground truth; bad input is refused.

use std::path::Path;

use windcap::footage::{Clip, OpenOptions, SampleDepth, read_image, write_png};
use windcap::mask::{Background, MaskOptions, read_mask, run_mask};
use windcap::synth::{SynthOptions, write_synth};

/// The share of pixels, over all frames, where the mask agrees with the truth's coverage mask.
fn agreement(masks: &Path, truth: &Path, names: &[String], w: usize, h: usize) -> f64 {
    let mut same = 0usize;
    for name in names {
        let m = read_mask(&masks.join(format!("{name}.png")), w, h).unwrap();
        let t = read_mask(&truth.join(format!("{name}.png")), w, h).unwrap();
        same += m.iter().zip(&t).filter(|(a, b)| a == b).count();
    }
    same as f64 / (names.len() * w * h) as f64
}

fn mask_synthetic(noise: f64, clean: usize) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { frames: 12, background_frames: 30, noise_sigma: noise, ..SynthOptions::default() };
    write_synth(&o, dir.path()).unwrap();
    let clip = Clip::open(&dir.path().join("frames"), &OpenOptions::default()).unwrap();
    let bg = Background::Clip(Clip::open(&dir.path().join("background"), &OpenOptions::default()).unwrap());
    let options = MaskOptions { clean_radius: clean, ..MaskOptions::default() };
    let out = dir.path().join("out");
    let report = run_mask(&clip, &bg, &options, &out).unwrap();
    assert_eq!(report.frames, 12);
    agreement(&out.join("masks"), &dir.path().join("coverage"), clip.frame_names(), o.width, o.height)
}

#[test]
fn mask_agrees_with_the_true_silhouette() {
    let a = mask_synthetic(0.01, 1);
    println!("mask agreement with the true silhouette: {:.4}", a);
    assert!(a >= 0.98, "agreement {a}");
}

#[test]
fn mask_stays_usable_with_doubled_noise() {
    let a = mask_synthetic(0.02, 1);
    println!("mask agreement with doubled sensor noise: {:.4}", a);
    assert!(a >= 0.98, "agreement {a}");
}

#[test]
fn without_clean_up_the_95_percent_test_flags_about_5_percent_of_background() {
    // The raw test is what the paper describes: 1 background pixel in 20 lands outside the
    // 95% region. Its agreement is bounded by that, which is why the clean-up is on by default.
    let a = mask_synthetic(0.01, 0);
    println!("mask agreement without clean-up: {:.4}", a);
    assert!(a > 0.93 && a < 0.98, "agreement {a}");
}

#[test]
fn masked_frames_are_black_exactly_where_the_mask_is_background() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { width: 160, height: 120, frames: 3, background_frames: 10, ..SynthOptions::default() };
    write_synth(&o, dir.path()).unwrap();
    let clip = Clip::open(&dir.path().join("frames"), &OpenOptions::default()).unwrap();
    let bg = Background::Clip(Clip::open(&dir.path().join("background"), &OpenOptions::default()).unwrap());
    let out = dir.path().join("out");
    run_mask(&clip, &bg, &MaskOptions::default(), &out).unwrap();
    for frame in clip.read_all().unwrap() {
        let mask = read_mask(&out.join(format!("masks/{}.png", frame.name)), 160, 120).unwrap();
        let masked = read_image(&out.join(format!("masked/{}.png", frame.name))).unwrap();
        let plant = mask.iter().filter(|&&m| m == 255).count();
        assert!(plant > 500, "the plant is in view");
        for (i, &m) in mask.iter().enumerate() {
            let (a, b) = (&masked.rgb[3 * i..3 * i + 3], &frame.rgb[3 * i..3 * i + 3]);
            if m == 255 { assert_eq!(a, b) } else { assert_eq!(a, [0.0; 3]) }
        }
    }
}

#[test]
fn median_background_recovers_a_moving_object() {
    // A dark square crossing a noisy light background: no pixel is covered for long, so the
    // temporal median is the background, and the mask is the square.
    let dir = tempfile::tempdir().unwrap();
    let (w, h, n) = (80usize, 40usize, 15usize);
    let mut seed = 12345u64;
    let mut noise = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.02
    };
    for f in 0..n {
        let x0 = 2 + 5 * f;
        let mut rgb = vec![0f32; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let inside = (x0..x0 + 8).contains(&x) && (16..24).contains(&y);
                for c in 0..3 {
                    rgb[3 * (y * w + x) + c] = if inside { 0.2 } else { 0.85 + noise() };
                }
            }
        }
        write_png(&dir.path().join(format!("sq.{f:04}.png")), w, h, &rgb, SampleDepth::U8).unwrap();
    }
    let clip = Clip::open(dir.path(), &OpenOptions::default()).unwrap();
    let out = dir.path().join("out");
    run_mask(&clip, &Background::Median, &MaskOptions::default(), &out).unwrap();
    for f in 0..n {
        let mask = read_mask(&out.join(format!("masks/sq.{f:04}.png")), w, h).unwrap();
        let x0 = 2 + 5 * f;
        let wrong = (0..w * h)
            .filter(|&i| {
                let (x, y) = (i % w, i / w);
                let inside = (x0..x0 + 8).contains(&x) && (16..24).contains(&y);
                (mask[i] == 255) != inside
            })
            .count();
        assert_eq!(wrong, 0, "frame {f}: {wrong} pixels wrong");
    }
}

#[test]
fn background_of_another_size_or_one_frame_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let small = SynthOptions { width: 96, height: 72, frames: 2, background_frames: 3, ..SynthOptions::default() };
    let big = SynthOptions { width: 128, height: 96, ..small.clone() };
    write_synth(&small, &dir.path().join("small")).unwrap();
    write_synth(&big, &dir.path().join("big")).unwrap();
    let clip = Clip::open(&dir.path().join("small/frames"), &OpenOptions::default()).unwrap();
    let other = Background::Clip(Clip::open(&dir.path().join("big/background"), &OpenOptions::default()).unwrap());
    let err = run_mask(&clip, &other, &MaskOptions::default(), &dir.path().join("o")).unwrap_err();
    assert!(err.to_string().contains("128x96") && err.to_string().contains("96x72"), "{err}");

    let one = dir.path().join("one");
    std::fs::create_dir(&one).unwrap();
    std::fs::copy(dir.path().join("small/background/background.0000.png"), one.join("b.png")).unwrap();
    let one = Background::Clip(Clip::open(&one, &OpenOptions::default()).unwrap());
    let err = run_mask(&clip, &one, &MaskOptions::default(), &dir.path().join("o")).unwrap_err();
    assert!(err.to_string().contains("1 frame"), "{err}");

    let bad = MaskOptions { confidence: 1.5, ..MaskOptions::default() };
    let bg = Background::Clip(Clip::open(&dir.path().join("small/background"), &OpenOptions::default()).unwrap());
    let err = run_mask(&clip, &bg, &bad, &dir.path().join("o")).unwrap_err();
    assert!(err.to_string().starts_with("confidence: 1.5"), "{err}");
    assert!(err.render(windcap::cli::flag).starts_with("--confidence: 1.5"), "{err}");
}

//! Background model: masks agree with the synthetic ground truth; bad input is refused.

use std::path::Path;

use windcap::footage::{Clip, OpenOptions, SampleDepth, read_image, write_png};
use windcap::mask::{Background, MaskOptions, read_mask, run_mask};
use windcap::synth::{SynthOptions, write_synth};

/// The share of pixels, over all frames, where the mask agrees with the truth's coverage mask.
/// The mask windcap wrote for clip frame `index` (named by its time code, from 1001).
fn mask_of(masks: &Path, index: usize) -> std::path::PathBuf {
    masks.join(format!("frame.{:04}.png", 1001 + index))
}

fn agreement(masks: &Path, truth: &Path, names: &[String], w: usize, h: usize) -> f64 {
    let mut same = 0usize;
    for (i, name) in names.iter().enumerate() {
        let m = read_mask(&mask_of(masks, i), w, h).unwrap();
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
        let mask = read_mask(&mask_of(&out.join("masks"), frame.index), 160, 120).unwrap();
        let masked = read_image(&mask_of(&out.join("masked"), frame.index)).unwrap();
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
        let mask = read_mask(&mask_of(&out.join("masks"), f), w, h).unwrap();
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

/// Intersection over union of the plant pixels of two sets of masks, over all frames.
fn plant_iou(masks: &Path, truth: &Path, names: &[String], w: usize, h: usize) -> f64 {
    let (mut both, mut either) = (0usize, 0usize);
    for (i, name) in names.iter().enumerate() {
        let m = read_mask(&mask_of(masks, i), w, h).unwrap();
        let t = read_mask(&truth.join(format!("{name}.png")), w, h).unwrap();
        both += m.iter().zip(&t).filter(|(a, b)| **a == 255 && **b == 255).count();
        either += m.iter().zip(&t).filter(|(a, b)| **a == 255 || **b == 255).count();
    }
    both as f64 / either.max(1) as f64
}

#[test]
fn without_a_clean_plate_the_segmentation_finds_the_plant() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { frames: 40, background_frames: 2, ..SynthOptions::default() };
    write_synth(&o, dir.path()).unwrap();
    let clip = Clip::open(&dir.path().join("frames"), &OpenOptions::default()).unwrap();
    let out = dir.path().join("seg");
    let report = run_mask(&clip, &Background::Segment, &MaskOptions::default(), &out).unwrap();
    let truth = dir.path().join("coverage");
    let iou = plant_iou(&out.join("masks"), &truth, clip.frame_names(), o.width, o.height);
    let median = dir.path().join("median");
    run_mask(&clip, &Background::Median, &MaskOptions::default(), &median).unwrap();
    let iou_median = plant_iou(&median.join("masks"), &truth, clip.frame_names(), o.width, o.height);
    println!(
        "segmentation without a background: IoU {iou:.3} with the true silhouette (median background {iou_median:.3}); \
         green threshold {:?}, noise sigma {:?}, coverage {:.3}",
        report.green_threshold, report.noise_sigma, report.coverage
    );
    assert!(iou >= 0.85, "IoU {iou}");
    assert!(iou > iou_median, "{iou} against the median background's {iou_median}");
    assert_eq!(report.background, "segment");
    assert!(report.threshold.is_none() && report.green_threshold.is_some());
    // The synthetic sensor noise is 0.01 per channel; the luminance's is about that.
    let sigma = report.noise_sigma.unwrap();
    assert!((0.004..0.02).contains(&sigma), "noise sigma {sigma}");
}

#[test]
fn a_matte_is_the_mask_and_a_matte_of_another_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { width: 96, height: 72, frames: 4, background_frames: 2, ..SynthOptions::default() };
    write_synth(&o, dir.path()).unwrap();
    let clip = Clip::open(&dir.path().join("frames"), &OpenOptions::default()).unwrap();
    let options = MaskOptions { clean_radius: 0, ..MaskOptions::default() };
    // A sequence: the true silhouettes themselves, a frame per frame.
    let matte = Background::Matte(Clip::open(&dir.path().join("coverage"), &OpenOptions::default()).unwrap());
    let out = dir.path().join("seq");
    let report = run_mask(&clip, &matte, &options, &out).unwrap();
    assert_eq!(report.background, "matte");
    for (i, name) in clip.frame_names().iter().enumerate() {
        let m = read_mask(&mask_of(&out.join("masks"), i), 96, 72).unwrap();
        let t = read_mask(&dir.path().join(format!("coverage/{name}.png")), 96, 72).unwrap();
        assert_eq!(m, t, "{name}: the mask is the matte");
    }
    // A still: one matte for every frame.
    let still = dir.path().join("coverage/frame.0002.png");
    let out = dir.path().join("still");
    run_mask(&clip, &Background::Matte(Clip::open(&still, &OpenOptions::default()).unwrap()), &options, &out).unwrap();
    let want = read_mask(&still, 96, 72).unwrap();
    for i in 0..clip.frame_names().len() {
        assert_eq!(read_mask(&mask_of(&out.join("masks"), i), 96, 72).unwrap(), want);
    }
    // Another camera's matte, and a sequence of the wrong length.
    let small = dir.path().join("small.png");
    write_png(&small, 48, 36, &vec![1.0; 48 * 36 * 3], SampleDepth::U8).unwrap();
    let wrong = Background::Matte(Clip::open(&small, &OpenOptions::default()).unwrap());
    let err = run_mask(&clip, &wrong, &options, &dir.path().join("x")).unwrap_err();
    assert!(err.render(windcap::cli::flag).starts_with("--matte: the matte is 48x36"), "{err}");
    let two = dir.path().join("two");
    std::fs::create_dir(&two).unwrap();
    for k in 0..2 {
        std::fs::copy(&still, two.join(format!("m.{k:04}.png"))).unwrap();
    }
    let short = Background::Matte(Clip::open(&two, &OpenOptions::default()).unwrap());
    let err = run_mask(&clip, &short, &options, &dir.path().join("y")).unwrap_err();
    assert!(err.render(windcap::cli::flag).contains("--matte: the matte has 2 frames and the clip 4"), "{err}");
}

/// Masks, without a plate, a 120x90 clip on grey-brown ground (noisy): a green square swaying
/// left and right over rows `rows` (the plant) and a static green band along the top 12 rows
/// (a hedge). Returns per frame the hedge pixels masked beyond `margin` columns of the square,
/// and the share of the square's inner pixels masked.
fn sway_beside_a_hedge(rows: std::ops::Range<usize>, margin: usize) -> (usize, f64) {
    let dir = tempfile::tempdir().unwrap();
    let (w, h, n) = (120usize, 90usize, 20usize);
    let mut seed = 777u64;
    let mut noise = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.02
    };
    let plant_x = |f: usize| 50 + [0usize, 3, 6, 8, 6, 3][f % 6];
    for f in 0..n {
        let mut rgb = vec![0f32; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let px = plant_x(f);
                let colour = if (px..px + 16).contains(&x) && rows.contains(&y) {
                    [0.15, 0.5, 0.12]
                } else if y < 12 {
                    [0.1, 0.35, 0.08]
                } else {
                    [0.55f32, 0.5, 0.42]
                };
                for c in 0..3 {
                    rgb[3 * (y * w + x) + c] = colour[c] + noise();
                }
            }
        }
        write_png(&dir.path().join(format!("sh.{f:04}.png")), w, h, &rgb, SampleDepth::U8).unwrap();
    }
    let clip = Clip::open(dir.path(), &OpenOptions::default()).unwrap();
    let out = dir.path().join("out");
    run_mask(&clip, &Background::Segment, &MaskOptions::default(), &out).unwrap();
    let (mut hedge, mut plant, mut plant_px) = (0, 0, 0);
    for f in 0..n {
        let mask = read_mask(&mask_of(&out.join("masks"), f), w, h).unwrap();
        for (i, &m) in mask.iter().enumerate() {
            let (x, y) = (i % w, i / w);
            let on = m == 255;
            let (left, right) = (plant_x(0).saturating_sub(margin), plant_x(3) + 16 + margin);
            if y < 12 && !rows.contains(&y) && !(left..right).contains(&x) {
                hedge += on as usize;
            } else if (plant_x(f) + 2..plant_x(f) + 14).contains(&x) && (rows.start + 2..rows.end - 2).contains(&y) {
                plant_px += 1;
                plant += on as usize;
            }
        }
    }
    (hedge, plant as f64 / plant_px as f64)
}

#[test]
fn without_a_plate_still_vegetation_is_not_the_plant() {
    let (hedge, plant) = sway_beside_a_hedge(30..50, 0);
    assert_eq!(hedge, 0, "the static hedge is scenery");
    assert!(plant >= 0.9, "{plant} of the plant's pixels found");
}

#[test]
fn without_a_plate_a_hedge_the_plant_sways_against_stays_scenery() {
    // The square's green touches the hedge's: one vegetation-coloured region, a small share of
    // which moves. Only the hedge near the plant's motion may come in.
    let (hedge, plant) = sway_beside_a_hedge(12..32, 4);
    assert_eq!(hedge, 0, "the static hedge away from the plant is scenery");
    assert!(plant >= 0.9, "{plant} of the plant's pixels found");
}

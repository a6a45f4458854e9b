//! Synthetic shrub: deterministic, and its truth follows the picture.

use std::path::Path;

use windcap::synth::raster::apply;
use windcap::synth::truth::Truth;
use windcap::synth::{Shot, SynthOptions, Take, write_synth};

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for sub in ["frames", "background", "coverage"] {
        let mut names: Vec<_> = std::fs::read_dir(dir.join(sub)).unwrap().map(|e| e.unwrap().path()).collect();
        names.sort();
        for p in names {
            out.push((p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()));
        }
    }
    for f in ["truth.json", "leaf_ids.png"] {
        out.push((f.to_string(), std::fs::read(dir.join(f)).unwrap()));
    }
    out
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let o =
        SynthOptions { width: 160, height: 120, frames: 8, background_frames: 3, seed: 3, ..SynthOptions::default() };
    write_synth(&o, &dir.path().join("a")).unwrap();
    write_synth(&o, &dir.path().join("b")).unwrap();
    write_synth(&SynthOptions { seed: 4, ..o.clone() }, &dir.path().join("c")).unwrap();
    let (a, b, c) = (files(&dir.path().join("a")), files(&dir.path().join("b")), files(&dir.path().join("c")));
    assert_eq!(a.len(), 8 + 3 + 8 + 2);
    assert!(a == b, "the same seed must give the same bytes");
    assert_ne!(a[0].1, c[0].1);
    assert_ne!(a.last(), c.last());
}

#[test]
fn truth_round_trips_and_describes_the_default_shot() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { frames: 150, background_frames: 2, ..SynthOptions::default() };
    let scene = Shot::build(&o).unwrap();
    let truth = Truth::of(&scene);
    let path = dir.path().join("truth.json");
    windcap::output::write_json(&path, &truth).unwrap();
    let back: Truth = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    // Every value comes back as it was written (serde_json's float round trip is exact).
    assert_eq!(serde_json::to_value(&back).unwrap(), serde_json::to_value(&truth).unwrap());
    assert_eq!(back.terminals.len(), 8);
    let depth = back.joints.iter().map(|j| j.depth).max().unwrap();
    assert!((3..=4).contains(&depth), "hierarchy depth {depth}");
    assert_eq!(back.joints[0].parent, -1);
    for j in &back.joints[1..] {
        assert!(j.parent >= 0 && (j.parent as usize) < j.id);
        assert_eq!(j.positions_2d.len(), 150);
    }
    assert!(!back.gust_frames.is_empty() && !back.calm_frames.is_empty());
    assert!(back.gust_frames.iter().all(|g| !back.calm_frames.contains(g)));
    // Gusts move the terminal joints further per frame than calm air does.
    let speed = |frames: &[usize]| {
        let mut sum = 0.0;
        for &t in &back.terminals {
            let p = &back.joints[t].positions_2d;
            for &f in frames.iter().filter(|&&f| f + 1 < 150) {
                sum += ((p[f + 1][0] - p[f][0]).powi(2) + (p[f + 1][1] - p[f][1]).powi(2)).sqrt();
            }
        }
        sum / frames.len() as f64
    };
    assert!(speed(&back.gust_frames) > 3.0 * speed(&back.calm_frames));
    // Branch lengths are fixed: every branch keeps its length in 3D at every frame.
    for j in &back.joints[1..] {
        let parent = &back.joints[j.parent as usize];
        for f in 0..150 {
            let (a, b) = (parent.positions_3d[f], j.positions_3d[f]);
            let len = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
            assert!((len - j.length_m).abs() < 1e-9);
        }
    }
}

/// Bilinear sample of a colour image at `(x, y)`.
fn sample(rgb: &[f32], w: usize, x: f64, y: f64) -> [f32; 3] {
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let px = |xx: usize, yy: usize, c: usize| rgb[3 * (yy * w + xx) + c];
    [0, 1, 2].map(|c| {
        let top = px(x0, y0, c) * (1.0 - fx) + px(x0 + 1, y0, c) * fx;
        let bottom = px(x0, y0 + 1, c) * (1.0 - fx) + px(x0 + 1, y0 + 1, c) * fx;
        top * (1.0 - fy) + bottom * fy
    })
}

#[test]
fn points_followed_through_leaf_affines_keep_their_leaf_and_colour() {
    let o = SynthOptions::default();
    let scene = Shot::build(&o).unwrap();
    let (w, h) = (o.width, o.height);
    let first = scene.render(0, Take::Plant, false);
    // Sample points well inside visible leaves at frame 0: the 5x5 block around them is all
    // one leaf.
    let mut points = Vec::new();
    for y in (10..h - 10).step_by(7) {
        for x in (10..w - 10).step_by(7) {
            let id = first.leaf_ids[y * w + x];
            let solid = id >= 0 && (0..25).all(|k| first.leaf_ids[(y + k / 5 - 2) * w + x + k % 5 - 2] == id);
            if solid {
                points.push((x as f64, y as f64, id as usize));
            }
        }
    }
    // The default first frame's solid leaf pixels on a 7-pixel grid (the shot is deterministic).
    assert_eq!(points.len(), 918, "sample points");
    let mut followed = 0usize;
    let mut same_leaf = 0usize;
    let mut colour_error = Vec::new();
    let mut wrong_leaf_error = Vec::new();
    for frame in [20, 60, 80, 100, 149] {
        let later = scene.render(frame, Take::Plant, false);
        for &(x, y, id) in &points {
            let (tx, ty) = apply(&scene.leaf_motion(id, frame).unwrap(), x, y);
            if !(2.0..(w - 3) as f64).contains(&tx) || !(2.0..(h - 3) as f64).contains(&ty) {
                continue;
            }
            followed += 1;
            let top = later.leaf_ids[ty.round() as usize * w + tx.round() as usize];
            if top != id as i32 {
                continue; // hidden behind another leaf at this frame
            }
            same_leaf += 1;
            let a = sample(&first.rgb, w, x, y);
            let b = sample(&later.rgb, w, tx, ty);
            colour_error.push((0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f32::max));
            // Following the point with another leaf's motion must land somewhere else.
            let other = (id + 57) % scene.plant.leaves.len();
            let (ox, oy) = apply(&scene.leaf_motion(other, frame).unwrap(), x, y);
            if (2.0..(w - 3) as f64).contains(&ox) && (2.0..(h - 3) as f64).contains(&oy) {
                let c = sample(&later.rgb, w, ox, oy);
                wrong_leaf_error.push((0..3).map(|k| (a[k] - c[k]).abs()).fold(0.0, f32::max));
            }
        }
    }
    let median = |v: &mut Vec<f32>| {
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    let share_visible = same_leaf as f64 / followed as f64;
    let (good, bad) = (median(&mut colour_error), median(&mut wrong_leaf_error));
    let within = colour_error.iter().filter(|&&e| e < 0.06).count() as f64 / colour_error.len() as f64;
    println!(
        "followed {followed}, on their own leaf {share_visible:.3}, median colour error {good:.4} (another leaf's map: {bad:.4}), {within:.3} within 0.06"
    );
    assert!(share_visible > 0.5);
    assert!(good < 0.02, "median colour error {good}");
    assert!(within > 0.9, "only {within} of followed points keep their colour");
    assert!(bad > 5.0 * good, "another leaf's motion should not fit: {bad} vs {good}");
}

#[test]
fn bad_options_are_refused() {
    for o in [
        SynthOptions { terminals: 0, ..SynthOptions::default() },
        SynthOptions { frames: 1, ..SynthOptions::default() },
        SynthOptions { width: 10, ..SynthOptions::default() },
        SynthOptions { noise_sigma: f64::NAN, ..SynthOptions::default() },
    ] {
        let err = Shot::build(&o).unwrap_err();
        assert_eq!(err.kind(), windcap::ErrorKind::Invalid, "{err}");
    }
}

/// Footage as a camera gives it: the shake moves the picture by the truth's camera motion, the
/// flicker scales its brightness, and motion blur softens moving leaves without moving the
/// truth (the leaf on top and every leaf's motion are those of the frame's own time).
#[test]
fn as_filmed_footage_keeps_its_truth() {
    let base = SynthOptions {
        width: 200,
        height: 150,
        frames: 12,
        background_frames: 2,
        noise_sigma: 0.0,
        ..SynthOptions::default()
    };
    let sharp = Shot::build(&base).unwrap();
    let blurred = Shot::build(&SynthOptions {
        filming: windcap::synth::Filming { shutter: 1.0, ..Default::default() },
        ..base.clone()
    })
    .unwrap();
    // The fastest-moving frame: the largest leaf displacement from the frame before.
    let speed = |f: usize| {
        (0..sharp.plant.leaves.len())
            .map(|l| (sharp.poses[f].leaf_positions[l] - sharp.poses[f - 1].leaf_positions[l]).norm())
            .fold(0.0, f64::max)
    };
    let f = (1..base.frames - 1).max_by(|a, b| speed(*a).total_cmp(&speed(*b))).unwrap();
    let (s, b) = (sharp.render(f, Take::Plant, false), blurred.render(f, Take::Plant, false));
    assert_eq!(s.leaf_ids, b.leaf_ids, "the leaf on top is the frame's own");
    // Blur lowers the picture's detail: the summed gradient over the plant.
    let detail = |rgb: &[f32]| -> f64 {
        let w = base.width;
        (1..base.height)
            .flat_map(|y| (1..w).map(move |x| (x, y)))
            .filter(|&(x, y)| s.coverage[y * w + x] > 0.5)
            .map(|(x, y)| {
                ((rgb[3 * (y * w + x) + 1] - rgb[3 * (y * w + x - 1) + 1]).abs()
                    + (rgb[3 * (y * w + x) + 1] - rgb[3 * ((y - 1) * w + x) + 1]).abs()) as f64
            })
            .sum()
    };
    let (ds, db) = (detail(&s.rgb), detail(&b.rgb));
    println!("motion blur at frame {f}: detail {db:.1} against {ds:.1} sharp");
    assert!(db < 0.97 * ds, "{db} vs {ds}");
    assert_eq!(Truth::of(&sharp).leaves[0].motion, Truth::of(&blurred).leaves[0].motion);
    // A shake moves the picture as the truth says, and flicker scales it.
    let shaken = Shot::build(&SynthOptions {
        filming: windcap::synth::Filming { shake_px: 4.0, flicker: 0.2, ..Default::default() },
        ..base.clone()
    })
    .unwrap();
    let truth = Truth::of(&shaken);
    let motion = truth.camera_motion.as_ref().expect("a shaking camera's motion is recorded");
    let gain = truth.exposure.as_ref().expect("a flickering exposure is recorded");
    assert_eq!((motion[0], gain[0]), ([1.0, 0.0, 0.0, 0.0], 1.0));
    let moved = motion.iter().map(|m| m[2].hypot(m[3])).fold(0.0, f64::max);
    assert!(moved > 1.0 && moved < 12.0, "{moved}");
    let f = (0..base.frames)
        .max_by(|a, b| motion[*a][2].hypot(motion[*a][3]).total_cmp(&motion[*b][2].hypot(motion[*b][3])))
        .unwrap();
    let (plain, shook) = (sharp.render(f, Take::Plant, false), shaken.render(f, Take::Plant, false));
    let w = base.width;
    // The median difference between the plain frame at (x, y), brighter or darker by the gain,
    // and the shaken one where `map` puts (x, y), over the plant.
    let median_difference = |m: [f64; 4]| {
        let mut errors = Vec::new();
        for y in (20..130).step_by(3) {
            for x in (20..180).step_by(3) {
                let (u, v) = (m[0] * x as f64 - m[1] * y as f64 + m[2], m[1] * x as f64 + m[0] * y as f64 + m[3]);
                if plain.coverage[y * w + x] < 1.0 {
                    continue;
                }
                let (a, b) = (plain.rgb[3 * (y * w + x) + 1] * gain[f], sample(&shook.rgb, w, u, v)[1]);
                errors.push((a.min(1.0) - b).abs());
            }
        }
        errors.sort_by(f32::total_cmp);
        (errors.len(), errors[errors.len() / 2])
    };
    let ((n, moved_by_truth), (_, unmoved)) = (median_difference(motion[f]), median_difference([1.0, 0.0, 0.0, 0.0]));
    println!(
        "shake at frame {f}: {n} plant samples, median difference {moved_by_truth:.4} through the truth's camera motion, {unmoved:.4} without"
    );
    assert!(n > 200 && moved_by_truth < 0.03 && unmoved > 2.0 * moved_by_truth, "{moved_by_truth} {unmoved}");
}

//! Tracking: accuracy against the synthetic shot's exact truth, sub-pixel recovery of a known
//! shift, and clear reports for clips that cannot be tracked.

use std::path::Path;

use windcap::footage::{Clip, OpenOptions, SampleDepth, write_png};
use windcap::mask::Background;
use windcap::synth::raster::apply;
use windcap::synth::{Shot, SynthOptions, Take, write_synth};
use windcap::track::{TrackOptions, Tracks, read_tracks, track_clip, write_tracks};

/// Every error (pixels) of the complete tracks on a leaf, over all frames, against the truth.
fn truth_errors(scene: &Shot, tracks: &Tracks) -> (usize, Vec<f64>) {
    let w = scene.options.width;
    let ids = scene.render(0, Take::Plant, false).leaf_ids;
    let mut errors = Vec::new();
    let mut on_leaf = 0;
    for t in tracks.complete_tracks() {
        let [x0, y0] = t.positions[0].unwrap();
        let leaf = ids[y0.round() as usize * w + x0.round() as usize];
        if leaf < 0 {
            continue; // on a branch, whose truth is not a leaf's
        }
        on_leaf += 1;
        for (f, p) in t.positions.iter().enumerate() {
            let [x, y] = p.unwrap();
            let (tx, ty) = apply(&scene.leaf_motion(leaf as usize, f).unwrap(), x0 as f64, y0 as f64);
            errors.push(((x as f64 - tx).powi(2) + (y as f64 - ty).powi(2)).sqrt());
        }
    }
    errors.sort_by(f64::total_cmp);
    (on_leaf, errors)
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn open(dir: &Path) -> (Clip, Background) {
    let clip = Clip::open(&dir.join("frames"), &OpenOptions::default()).unwrap();
    let bg = Background::Clip(Clip::open(&dir.join("background"), &OpenOptions::default()).unwrap());
    (clip, bg)
}

#[test]
fn default_clip_tracks_200_features_without_drift_and_refinement_is_what_removes_it() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions::default();
    let scene = write_synth(&o, dir.path()).unwrap();
    assert!(!scene.wind.gust_frames.is_empty());
    let (clip, bg) = open(dir.path());
    let tracks = track_clip(&clip, &bg, &TrackOptions::default()).unwrap();
    assert_eq!(
        tracks.complete_tracks().count(),
        200,
        "{} complete of {} candidates",
        tracks.complete,
        tracks.candidates
    );
    let (on_leaf, e) = truth_errors(&scene, &tracks);
    let (median, p90) = (percentile(&e, 0.5), percentile(&e, 0.9));
    println!(
        "refined: {on_leaf} tracks on leaves, median error {median:.3} px, 90th percentile {p90:.3} px, max {:.2}",
        e[e.len() - 1]
    );
    assert!(on_leaf >= 190);
    assert!(median <= 0.3, "median {median}");
    assert!(p90 <= 1.0, "90th percentile {p90}");

    let mut plain = TrackOptions::default();
    plain.step.refine = None;
    let unrefined = track_clip(&clip, &bg, &plain).unwrap();
    let (_, e0) = truth_errors(&scene, &unrefined);
    let (median0, p900) = (percentile(&e0, 0.5), percentile(&e0, 0.9));
    println!("--refine none: median error {median0:.3} px, 90th percentile {p900:.3} px");
    assert!(median0 > 3.0 * median && p900 > 3.0 * p90, "refinement should cut the drift several times");

    // tracks.json round-trips.
    let path = dir.path().join("tracks.json");
    write_tracks(&path, &tracks).unwrap();
    assert_eq!(read_tracks(&path).unwrap(), tracks);
}

/// A smooth texture with detail at several scales, evaluated exactly at any point.
fn texture(x: f64, y: f64) -> f64 {
    let mut v = 0.5;
    for (i, (fx, fy)) in [(0.21, 0.13), (-0.11, 0.27), (0.33, -0.19), (0.07, 0.41), (0.45, 0.05)].iter().enumerate() {
        v += 0.08 * ((fx * x + fy * y) + i as f64 * 1.7).sin() * (0.9 * (fy * x - fx * y) + i as f64).cos();
    }
    v
}

#[test]
fn known_subpixel_shift_is_recovered_within_two_hundredths_of_a_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (160usize, 120usize);
    let frames_dir = dir.path().join("frames");
    std::fs::create_dir_all(&frames_dir).unwrap();
    let shift = [(0.0, 0.0), (0.37, -0.61), (1.12, -0.94)];
    for (f, (dx, dy)) in shift.iter().enumerate() {
        let rgb: Vec<f32> = (0..w * h)
            .flat_map(|i| {
                let v = texture((i % w) as f64 - dx, (i / w) as f64 - dy) as f32;
                [v, v, v]
            })
            .collect();
        write_png(&frames_dir.join(format!("f.{f:04}.png")), w, h, &rgb, SampleDepth::U16).unwrap();
    }
    let clip = Clip::open(&frames_dir, &OpenOptions::default()).unwrap();
    let mut o = TrackOptions { features: 30, ..TrackOptions::default() };
    o.mask.clean_radius = 0;
    // With the median background every pixel is "background"; a black background clip makes
    // every pixel plant, so features may sit anywhere.
    let bg_dir = dir.path().join("bg");
    std::fs::create_dir_all(&bg_dir).unwrap();
    for f in 0..2 {
        write_png(&bg_dir.join(format!("b.{f}.png")), w, h, &vec![0.0; 3 * w * h], SampleDepth::U8).unwrap();
    }
    let bg = Background::Clip(Clip::open(&bg_dir, &OpenOptions::default()).unwrap());
    let tracks = track_clip(&clip, &bg, &o).unwrap();
    // A uniform shift of a textured frame: every feature asked for is found and followed.
    assert_eq!((tracks.features.len(), tracks.complete_tracks().count()), (30, 30));
    // Each feature's error in the recovered shift, and the shift all features agree on.
    let mut errors = Vec::new();
    for (f, (dx, dy)) in shift.iter().enumerate().skip(1) {
        let (mut ex, mut ey) = (Vec::new(), Vec::new());
        for t in tracks.complete_tracks() {
            let ([x0, y0], [x, y]) = (t.positions[0].unwrap(), t.positions[f].unwrap());
            ex.push((x - x0) as f64 - dx);
            ey.push((y - y0) as f64 - dy);
            errors.push(((x - x0) as f64 - dx).hypot((y - y0) as f64 - dy));
        }
        ex.sort_by(f64::total_cmp);
        ey.sort_by(f64::total_cmp);
        let (mx, my) = (ex[ex.len() / 2], ey[ey.len() / 2]);
        println!("frame {f}: shift recovered to ({mx:+.4}, {my:+.4}) px");
        assert!(mx.abs() < 0.02 && my.abs() < 0.02, "frame {f}: recovered shift off by ({mx}, {my})");
    }
    errors.sort_by(f64::total_cmp);
    let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
    println!("per-feature shift error: median {median:.4} px, worst {worst:.4} px");
    assert!(median < 0.02, "median per-feature error {median}");
    assert!(worst < 0.05, "worst per-feature error {worst}");
}

#[test]
fn untrackable_clips_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { width: 160, height: 120, frames: 3, background_frames: 4, ..SynthOptions::default() };
    write_synth(&o, dir.path()).unwrap();
    let (_, bg) = open(dir.path());

    // One frame.
    let one = Clip::open(
        &dir.path().join("frames/frame.%04d.png"),
        &OpenOptions { frames: Some("0-0".parse().unwrap()), ..OpenOptions::default() },
    )
    .unwrap();
    let err = track_clip(&one, &bg, &TrackOptions::default()).unwrap_err();
    assert!(err.to_string().contains("at least 2"), "{err}");

    // A blank clip: the background itself, so there is no plant.
    let blank = Clip::open(&dir.path().join("background"), &OpenOptions::default()).unwrap();
    let err = track_clip(&blank, &bg, &TrackOptions::default()).unwrap_err();
    assert!(err.to_string().contains("no plant"), "{err}");

    // A background of another size.
    let other = tempfile::tempdir().unwrap();
    write_synth(&SynthOptions { width: 96, height: 72, ..o.clone() }, other.path()).unwrap();
    let (clip, _) = open(dir.path());
    let wrong = Background::Clip(Clip::open(&other.path().join("background"), &OpenOptions::default()).unwrap());
    let err = track_clip(&clip, &wrong, &TrackOptions::default()).unwrap_err();
    assert!(err.to_string().contains("96x72") && err.to_string().contains("160x120"), "{err}");
}

#[test]
fn a_plant_that_leaves_the_frame_loses_its_features_and_says_so() {
    // The clip is the plant sliding out to the right, 12 px a frame, then gone.
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { width: 320, height: 240, frames: 2, background_frames: 4, ..SynthOptions::default() };
    let scene = Shot::build(&o).unwrap();
    let first = scene.render(0, Take::Plant, false).rgb;
    let bgc = scene.render(0, Take::Background, false).rgb;
    let frames_dir = dir.path().join("frames");
    std::fs::create_dir_all(&frames_dir).unwrap();
    for f in 0..30usize {
        let shift = 12 * f;
        let rgb: Vec<f32> = (0..o.width * o.height)
            .flat_map(|i| {
                let (x, y) = (i % o.width, i / o.width);
                let src = if x >= shift { &first[3 * (y * o.width + x - shift)..][..3] } else { &bgc[3 * i..][..3] };
                [src[0], src[1], src[2]]
            })
            .collect();
        write_png(&frames_dir.join(format!("f.{f:04}.png")), o.width, o.height, &rgb, SampleDepth::U8).unwrap();
    }
    write_synth(&o, &dir.path().join("shot")).unwrap();
    let clip = Clip::open(&frames_dir, &OpenOptions::default()).unwrap();
    let bg = Background::Clip(Clip::open(&dir.path().join("shot/background"), &OpenOptions::default()).unwrap());
    let err = track_clip(&clip, &bg, &TrackOptions::default()).unwrap_err();
    assert!(err.to_string().contains("leave the frame"), "{err}");
}

#[test]
fn a_video_tracks_like_its_frames() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { width: 320, height: 240, frames: 12, background_frames: 6, ..SynthOptions::default() };
    write_synth(&o, dir.path()).unwrap();
    for (sub, name) in [("frames", "frame"), ("background", "background")] {
        let pattern = dir.path().join(format!("{sub}/{name}.%04d.png"));
        let video = dir.path().join(format!("{sub}.mp4"));
        crate::common::ffmpeg(&[
            "-framerate",
            "25",
            "-i",
            pattern.to_str().unwrap(),
            "-c:v",
            "libx264",
            "-qp",
            "0",
            "-pix_fmt",
            "yuv444p",
            video.to_str().unwrap(),
        ]);
    }
    let options = TrackOptions { features: 40, ..TrackOptions::default() };
    let (clip, bg) = open(dir.path());
    let from_frames = track_clip(&clip, &bg, &options).unwrap();
    let video = Clip::open(&dir.path().join("frames.mp4"), &OpenOptions::default()).unwrap();
    let video_bg = Background::Clip(Clip::open(&dir.path().join("background.mp4"), &OpenOptions::default()).unwrap());
    let from_video = track_clip(&video, &video_bg, &options).unwrap();
    assert_eq!(from_video.fps, 25.0);
    assert_eq!(from_video.complete_tracks().count(), 40, "every feature asked for, as from the frames");
    assert_eq!(from_frames.complete_tracks().count(), 40);
    // The same features (by their start) follow the same paths, to the codec's precision.
    let mut errors = Vec::new();
    for a in from_video.complete_tracks() {
        if let Some(b) = from_frames.complete_tracks().find(|b| b.positions[0] == a.positions[0]) {
            let ([x0, y0], [x1, y1]) = (a.positions[11].unwrap(), b.positions[11].unwrap());
            errors.push(((x0 - x1) as f64).hypot((y0 - y1) as f64));
        }
    }
    errors.sort_by(f64::total_cmp);
    assert!(errors.len() >= 10, "{} features common to both", errors.len());
    let median = errors[errors.len() / 2];
    println!("video against frames: {} common features, median end-point difference {median:.3} px", errors.len());
    assert!(median < 0.1, "median {median}");
}

/// A clip whose every pixel counts as plant (an all-white matte) with a static, strongly
/// textured post at its left edge, as real footage has window frames: the post's features are
/// found still and kept out of the tracks the clustering and the rig use.
#[test]
fn static_structure_is_kept_out_of_the_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { width: 200, height: 150, frames: 20, background_frames: 2, ..SynthOptions::default() };
    let shot = Shot::build(&o).unwrap();
    let frames = dir.path().join("frames");
    std::fs::create_dir(&frames).unwrap();
    let post = 0..36usize;
    for f in 0..o.frames {
        let mut rgb = shot.render(f, Take::Plant, true).rgb;
        for y in 0..o.height {
            for x in post.clone() {
                // 6-pixel blocks of dark and light, corners everywhere, the same in every frame
                // but for a sensor's noise of about 0.01.
                let noise = ((f * 7919 + y * 104729 + x * 1299709) % 1000) as f32 / 1000.0 - 0.5;
                let v = if ((x / 6) * 7 + (y / 6) * 3) % 5 < 2 { 0.1 } else { 0.9 } + 0.035 * noise;
                rgb[3 * (y * o.width + x)..3 * (y * o.width + x) + 3].copy_from_slice(&[v, v * 0.9, v * 0.8]);
            }
        }
        write_png(&frames.join(format!("frame.{f:04}.png")), o.width, o.height, &rgb, SampleDepth::U8).unwrap();
    }
    let white = dir.path().join("white.png");
    write_png(&white, o.width, o.height, &vec![1.0; 3 * o.width * o.height], SampleDepth::U8).unwrap();
    let clip = Clip::open(&frames, &OpenOptions::default()).unwrap();
    let matte = Background::Matte(Clip::open(&white, &OpenOptions::default()).unwrap());
    let tracks = track_clip(&clip, &matte, &TrackOptions { features: 60, ..TrackOptions::default() }).unwrap();
    // On the post: its whole 21-pixel tracking window inside it.
    let on_post = |t: &windcap::track::Track| (t.positions[0].unwrap()[0] as usize) + 10 < post.end;
    let kept_on_post = tracks.moving_tracks().filter(|t| on_post(t)).count();
    println!(
        "static structure: {} still tracks (noise {:.3} px), {} moving kept, {kept_on_post} of them on the post",
        tracks.still,
        tracks.noise_px,
        tracks.moving_tracks().count()
    );
    assert!(tracks.still >= 10, "the post's corners are found still: {}", tracks.still);
    assert_eq!(kept_on_post, 0, "no kept track lies on the static post");
    assert_eq!(tracks.moving_tracks().count(), 60, "every feature asked for moves: the still ones are extra");
    // With every track kept, the still ones are marked, and the clustering leaves them out.
    let all = TrackOptions { features: 60, keep_partial: true, ..TrackOptions::default() };
    let tracks = track_clip(&clip, &matte, &all).unwrap();
    let marked: Vec<_> = tracks.usable_tracks().filter(|t| t.still).collect();
    assert_eq!(marked.len(), tracks.still);
    let near_post = |t: &&windcap::track::Track| (t.positions[0].unwrap()[0] as usize) < post.end + 10;
    assert!(marked.iter().all(near_post), "only the post is still");
    let features = windcap::pipeline::extract::features_of(&tracks);
    assert!(marked.iter().all(|t| !features.ids.contains(&t.id)));
}

/// A video whose camera dropped frames (their time stamps jump) is animated as fast as it was
/// filmed: its tracks are resampled to the video's rate over its filmed duration, the dropped
/// frames filled in at their times, close to the tracks of every frame.
#[test]
fn dropped_frames_keep_the_filmed_duration() {
    let dir = tempfile::tempdir().unwrap();
    let o = SynthOptions { width: 320, height: 240, frames: 30, background_frames: 4, ..SynthOptions::default() };
    write_synth(&o, dir.path()).unwrap();
    let pattern = dir.path().join("frames/frame.%04d.png");
    let video = dir.path().join("dropped.mkv");
    // Frames 10 to 14 dropped, the others keeping their time stamps (lossless, so only the
    // timing differs from the frames).
    crate::common::ffmpeg(&[
        "-framerate",
        "25",
        "-i",
        pattern.to_str().unwrap(),
        "-vf",
        "select='not(between(n\\,10\\,14))'",
        "-fps_mode",
        "passthrough",
        "-c:v",
        "ffv1",
        video.to_str().unwrap(),
    ]);
    let clip = Clip::open(&video, &OpenOptions::default()).unwrap();
    assert_eq!(clip.info().frame_count, 25);
    let times = clip.info().frame_times.clone().expect("the stamps are uneven");
    assert!((times[10] - 0.6).abs() < 1e-6 && (times[24] - 1.16).abs() < 1e-6, "{times:?}");
    assert_eq!(clip.info().fps, 25.0, "the rate of the common spacing");
    let bg = Background::Clip(Clip::open(&dir.path().join("background"), &OpenOptions::default()).unwrap());
    let options = TrackOptions { features: 40, ..TrackOptions::default() };
    let out = dir.path().join("t");
    let summary = windcap::pipeline::extract::track(&clip, &bg, &options, &out, None).unwrap();
    let resampled = read_tracks(&out.join("tracks.json")).unwrap();
    assert_eq!(resampled, summary.tracks);
    assert_eq!((resampled.frames, resampled.fps), (30, 25.0), "1.16 s at 25 frames a second");
    assert_eq!(resampled.source_times.as_ref().map(Vec::len), Some(25));
    // Against the tracks of every frame: the same features (by their start) at the kept
    // frames and, filled in by interpolation, at the dropped ones.
    let (all, all_bg) = open(dir.path());
    let every = track_clip(&all, &all_bg, &options).unwrap();
    let (mut kept, mut filled) = (Vec::new(), Vec::new());
    for a in resampled.complete_tracks() {
        let Some(b) = every.complete_tracks().find(|b| b.positions[0] == a.positions[0]) else { continue };
        for f in 0..30 {
            let ([x0, y0], [x1, y1]) = (a.positions[f].unwrap(), b.positions[f].unwrap());
            let e = ((x0 - x1) as f64).hypot((y0 - y1) as f64);
            if (10..15).contains(&f) { filled.push(e) } else { kept.push(e) }
        }
    }
    for v in [&mut kept, &mut filled] {
        v.sort_by(f64::total_cmp);
    }
    assert!(kept.len() >= 200, "{} common features' frames", kept.len() / 25);
    let (k50, f50, f90) = (percentile(&kept, 0.5), percentile(&filled, 0.5), percentile(&filled, 0.9));
    println!(
        "dropped frames: kept frames median {k50:.3} px from every frame's tracks; filled-in frames median {f50:.3} px, 90th percentile {f90:.3} px"
    );
    assert!(k50 < 0.1, "{k50}");
    assert!(f50 < 1.5 && f90 < 4.0, "{f50} {f90}");
}

/// Where each frame's camera motion puts the image's corners and centre: the estimate against
/// the truth's, pixels.
fn camera_errors(scene: &Shot, camera: &[windcap::track::camera::Similarity]) -> Vec<f64> {
    let (w, h) = (scene.options.width as f64 - 1.0, scene.options.height as f64 - 1.0);
    let mut errors = Vec::new();
    for (s, truth) in camera.iter().zip(&scene.shake) {
        for p in [[0.0, 0.0], [w, 0.0], [0.0, h], [w, h], [w / 2.0, h / 2.0]] {
            let q = s.apply(p);
            let (tx, ty) = apply(truth, p[0], p[1]);
            errors.push((q[0] - tx).hypot(q[1] - ty));
        }
    }
    errors.sort_by(f64::total_cmp);
    errors
}

/// A tripod shaking by 3 pixels in front of scenery (out-of-focus vegetation, a post, the
/// ground), no clean plate: the camera's motion is estimated from the background within a few
/// tenths of a pixel, the tracks stay accurate as seen, their stabilised positions follow the
/// plant's own motion, and the textured scenery the shake makes look alive is found still.
#[test]
fn a_shaking_camera_is_estimated_and_removed() {
    let dir = tempfile::tempdir().unwrap();
    let filming = windcap::synth::Filming { shake_px: 3.0, flicker: 0.06, scenery: true, shutter: 0.0 };
    let o =
        SynthOptions { width: 320, height: 240, frames: 60, background_frames: 2, filming, ..SynthOptions::default() };
    let scene = write_synth(&o, dir.path()).unwrap();
    let clip = Clip::open(&dir.path().join("frames"), &OpenOptions::default()).unwrap();
    let options = TrackOptions { features: 100, ..TrackOptions::default() };
    let tracks = track_clip(&clip, &Background::Segment, &options).unwrap();
    let camera = tracks.camera.as_ref().expect("a 3-pixel shake is measurable");
    let e = camera_errors(&scene, camera);
    let (c50, cmax) = (percentile(&e, 0.5), e[e.len() - 1]);
    let (on_leaf, t) = truth_errors(&scene, &tracks);
    let (t50, t90) = (percentile(&t, 0.5), percentile(&t, 0.9));
    // Stabilised, against the plant's own motion: the truth mapped back through the true shake.
    let ids = scene.render(0, Take::Plant, false).leaf_ids;
    let mut s = Vec::new();
    for track in tracks.moving_tracks() {
        let [x0, y0] = track.positions[0].unwrap();
        let leaf = ids[y0.round() as usize * o.width + x0.round() as usize];
        if leaf < 0 {
            continue;
        }
        let unshake: Vec<_> = scene.shake.iter().map(|m| windcap::synth::raster::invert(m).unwrap()).collect();
        for (f, p) in tracks.stabilized(track).iter().enumerate() {
            let [x, y] = p.unwrap();
            let (sx, sy) = apply(&scene.leaf_motion(leaf as usize, f).unwrap(), x0 as f64, y0 as f64);
            let (tx, ty) = apply(&unshake[f], sx, sy);
            s.push((x as f64 - tx).hypot(y as f64 - ty));
        }
    }
    s.sort_by(f64::total_cmp);
    let (s50, s90) = (percentile(&s, 0.5), percentile(&s, 0.9));
    println!(
        "shaking camera ({:.2} px RMS estimated, {} references): camera error median {c50:.3} px, max {cmax:.3} px; \
         {on_leaf} tracks on leaves, as seen median {t50:.3} px, 90th percentile {t90:.3} px; stabilised against the \
         plant's own motion median {s50:.3} px, 90th percentile {s90:.3} px; {} still",
        tracks.camera_rms_px, tracks.camera_references, tracks.still
    );
    assert!(c50 <= 0.3 && cmax <= 1.0, "camera error median {c50}, max {cmax}");
    assert!(t50 <= 0.3 && t90 <= 1.0, "tracking error median {t50}, 90th percentile {t90}");
    assert!(s50 <= 0.35 && s90 <= 1.2, "stabilised error median {s50}, 90th percentile {s90}");
    // The post and the bare ground carry no moving track.
    let post = (0.04 * o.width as f32, 0.04 * o.width as f32 + (0.05 * o.width as f32).max(8.0));
    let trunk_x = scene.camera.origin_px.0 as f32;
    let on_scenery = |t: &&windcap::track::Track| {
        let [x, y] = t.positions[0].unwrap();
        (x > post.0 - 2.0 && x < post.1 + 2.0) || (y > o.height as f32 * 11.0 / 12.0 && (x - trunk_x).abs() > 25.0)
    };
    let moving_on_scenery = tracks.moving_tracks().filter(on_scenery).count();
    assert_eq!(moving_on_scenery, 0, "no moving track on the post or the ground");
    // Without stabilisation the camera is taken as fixed.
    let fixed = track_clip(
        &clip,
        &Background::Segment,
        &TrackOptions { stabilize: windcap::track::Stabilize::None, ..options },
    )
    .unwrap();
    assert!(fixed.camera.is_none() && fixed.camera_references == 0);
}

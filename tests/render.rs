//! Render: tiny frames of a bound plant through POV-Ray and Mitsuba 3, read back and checked
//! against the scene's own projection; the two renderers frame the same plant; finished frames
//! are skipped on a re-run; a frame whose renderer fails does not stop the others.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use windcap::footage::read_rgba_exr;
use windcap::render::asset::read_asset;
use windcap::render::scene::{CameraMove, camera_for};

use crate::common::{ok, small_skeleton, windcap};

/// The Mitsuba 3 program: `WINDCAP_MITSUBA`, or the test environment's (tools/test.sh puts it
/// in .venv).
fn mitsuba() -> PathBuf {
    let p = std::env::var_os("WINDCAP_MITSUBA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/mitsuba"));
    assert!(p.is_file(), "Mitsuba 3 is needed: ./tools/test.sh installs it into .venv ({})", p.display());
    p
}

/// A small bound plant: a short synthetic clip's skeleton driving a small target shrub.
fn bound_plant(dir: &Path) -> PathBuf {
    let d = |p: &str| dir.join(p).to_str().unwrap().to_string();
    small_skeleton(dir, 30, &["--start-frame", "1001"]);
    ok(&windcap(&["synth-mesh", "--out", &d("m"), "--triangles", "4000", "--levels", "3"]));
    ok(&windcap(&[
        "bind",
        "--skeleton",
        &d("k/skeleton.usda"),
        "--mesh",
        &d("m/shrub.glb"),
        "--out",
        &d("b/plant.usda"),
        "--rigid-parts",
    ]));
    dir.join("b/plant.usda")
}

fn alpha(path: &Path) -> (usize, usize, Vec<f32>) {
    let (w, h, px) = read_rgba_exr(path).unwrap();
    (w, h, px.iter().map(|p| p[3]).collect())
}

/// The arguments of a small render of `asset` into `out`, with `extra`.
fn render_args<'a>(asset: &'a str, out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["render", asset, "--frames", "1001-1003", "--resolution", "96x72", "--spp", "4", "--out", out];
    args.extend_from_slice(extra);
    args
}

fn render(asset: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    windcap(&render_args(asset.to_str().unwrap(), out.to_str().unwrap(), extra))
}

#[test]
fn both_renderers_draw_the_plant_where_the_camera_says_and_agree() {
    let dir = tempfile::tempdir().unwrap();
    let asset_path = bound_plant(dir.path());
    let mitsuba = mitsuba();
    let pov = dir.path().join("pov");
    let mts = dir.path().join("mts");
    ok(&render(&asset_path, &pov, &["--renderer", "povray", "--jobs", "2"]));
    ok(&render(&asset_path, &mts, &["--renderer", "mitsuba", "--mitsuba", mitsuba.to_str().unwrap()]));

    // Where the plant must be: its projected points, frame by frame.
    let asset = read_asset(&asset_path).unwrap();
    // The camera frames the clip-wide box; the plant must stay inside each frame's own projection.
    let (lo, hi) = asset.clip_bounds();
    for (k, code) in [1001, 1002, 1003].into_iter().enumerate() {
        let camera = camera_for(CameraMove::Fixed, lo, hi, k, 3, 96, 72);
        let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in asset.deform((code - 1001) as usize).iter().flatten() {
            let (x, y) = camera.project(&Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)).unwrap();
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        for dir in [&pov, &mts] {
            let (w, h, a) = alpha(&dir.join(format!("frame.{code}.exr")));
            assert_eq!((w, h), (96, 72));
            let inside = |x: usize, y: usize| {
                (x as f64) >= x0 - 1.5 && (x as f64) <= x1 + 1.5 && (y as f64) >= y0 - 1.5 && (y as f64) <= y1 + 1.5
            };
            let (mut stray, mut covered, mut box_pixels) = (0, 0, 0);
            for y in 0..h {
                for x in 0..w {
                    let v = a[y * w + x];
                    if inside(x, y) {
                        box_pixels += 1;
                        covered += (v > 0.5) as usize;
                    } else {
                        stray += (v > 0.05) as usize;
                    }
                }
            }
            println!(
                "{} frame {code}: {covered} of {box_pixels} pixels in the projected box covered, {stray} outside",
                dir.display()
            );
            assert_eq!(stray, 0, "plant outside its projected box");
            assert!(covered * 10 > box_pixels, "the plant should cover much of its box");
            assert!(dir.join(format!("frame.{code}.png")).is_file() && dir.join(format!("scenes/{code}")).is_dir());
        }
    }
    assert!(pov.join("contact_sheet.png").is_file() && mts.join("contact_sheet.png").is_file());

    // The two renderers draw the same plant, its leaves cut out of their cards alike: at
    // 160x120 and 16 samples, where the leaves are a few pixels long.
    let (pov_fine, mts_fine) = (dir.path().join("pov_fine"), dir.path().join("mts_fine"));
    let fine = |out: &Path, renderer: &[&str]| {
        let (asset, out) = (asset_path.to_str().unwrap(), out.to_str().unwrap());
        let mut args = vec!["render", asset, "--frames", "1001-1003x2", "--resolution", "160x120", "--spp", "16"];
        args.extend_from_slice(&["--out", out]);
        args.extend_from_slice(renderer);
        ok(&windcap(&args));
    };
    fine(&pov_fine, &["--renderer", "povray", "--jobs", "2"]);
    fine(&mts_fine, &["--renderer", "mitsuba", "--mitsuba", mitsuba.to_str().unwrap()]);
    for code in [1001, 1003] {
        let (_, _, a) = alpha(&pov_fine.join(format!("frame.{code}.exr")));
        let (_, _, b) = alpha(&mts_fine.join(format!("frame.{code}.exr")));
        // Over the coverage itself, and over coverage thresholded at a half.
        let both: f64 = a.iter().zip(&b).map(|(x, y)| x.min(*y) as f64).sum();
        let either: f64 = a.iter().zip(&b).map(|(x, y)| x.max(*y) as f64).sum();
        let iou = both / either;
        let hard = a.iter().zip(&b).filter(|(x, y)| **x > 0.5 && **y > 0.5).count() as f64
            / a.iter().zip(&b).filter(|(x, y)| **x > 0.5 || **y > 0.5).count() as f64;
        println!(
            "frame {code}: silhouette intersection over union, POV-Ray against Mitsuba, {iou:.3} ({hard:.3} at alpha 0.5)"
        );
        assert!(iou >= 0.95 && hard >= 0.95, "{iou} {hard}");
    }

    // Consecutive frames differ where the plant moved; the turntable's differ far more.
    let differ = |a: &[f32], b: &[f32]| a.iter().zip(b).filter(|(x, y)| (**x > 0.5) != (**y > 0.5)).count();
    let (_, _, f1) = alpha(&pov.join("frame.1001.exr"));
    let (_, _, f3) = alpha(&pov.join("frame.1003.exr"));
    let fixed_change = differ(&f1, &f3);
    let turn = dir.path().join("turn");
    ok(&render(&asset_path, &turn, &["--renderer", "povray", "--camera", "turntable"]));
    let (_, _, t1) = alpha(&turn.join("frame.1001.exr"));
    let (_, _, t2) = alpha(&turn.join("frame.1002.exr"));
    let turn_change = differ(&t1, &t2);
    let silhouette = f1.iter().filter(|a| **a > 0.5).count();
    println!(
        "pixels changing between frames: fixed camera {fixed_change}, turntable {turn_change}, of a {silhouette}-pixel silhouette"
    );
    // The plant sways a little between two frames two apart: some of its edge changes, never
    // most of it; a turntable's quarter of a turn moves far more.
    assert!(fixed_change > 0 && fixed_change < silhouette / 4, "{fixed_change} of {silhouette}");
    assert!(turn_change > 2 * fixed_change, "{turn_change} against {fixed_change}");
}

#[test]
fn a_rerun_skips_finished_frames_and_a_failing_frame_does_not_stop_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let asset = bound_plant(dir.path());
    let out = dir.path().join("r");
    ok(&render(&asset, &out, &["--renderer", "povray"]));
    let first = std::fs::metadata(out.join("frame.1002.exr")).unwrap().modified().unwrap();
    let again = render(&asset, &out, &["--renderer", "povray"]);
    ok(&again);
    assert!(
        String::from_utf8_lossy(&again.stdout).contains("0 rendered, 3 already complete"),
        "{}",
        String::from_utf8_lossy(&again.stdout)
    );
    assert_eq!(std::fs::metadata(out.join("frame.1002.exr")).unwrap().modified().unwrap(), first, "not rendered twice");
    // An interrupted frame (its EXR missing) is rendered again, and only it.
    std::fs::remove_file(out.join("frame.1003.exr")).unwrap();
    let resumed = render(&asset, &out, &["--renderer", "povray"]);
    ok(&resumed);
    assert!(String::from_utf8_lossy(&resumed.stdout).contains("1 rendered, 2 already complete"));

    // The previews as a movie, made without rendering anything again, with `--out` relative to
    // where windcap runs.
    let movie = crate::common::windcap_in(
        dir.path(),
        &render_args(asset.to_str().unwrap(), "r", &["--renderer", "povray", "--movie"]),
    );
    ok(&movie);
    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0"])
        .arg(out.join("movie.mp4"))
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&probe.stdout).trim(), "3");
    // A user's own scene template, and one missing what windcap must fill.
    let template = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/povray.pov")).unwrap();
    let mine = dir.path().join("mine.pov");
    std::fs::write(&mine, template.replace("ambient 0.35", "ambient 0.9")).unwrap();
    let custom = dir.path().join("custom");
    ok(&render(&asset, &custom, &["--renderer", "povray", "--scene-template", mine.to_str().unwrap()]));
    assert!(std::fs::read_to_string(custom.join("scenes/1001/scene.pov")).unwrap().contains("ambient 0.9"));
    std::fs::write(&mine, "// nothing to fill\n").unwrap();
    let bad =
        render(&asset, &dir.path().join("bad"), &["--renderer", "povray", "--scene-template", mine.to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("placeholder"));

    // A renderer that fails on frame 1002 only.
    let fake = dir.path().join("povray-fails-on-1002");
    std::fs::write(&fake, "#!/bin/sh\ncase \"$PWD\" in *1002) echo broken >&2; exit 3;; esac\nexec povray \"$@\"\n")
        .unwrap();
    std::fs::set_permissions(&fake, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let failing = dir.path().join("f");
    let out = render(&asset, &failing, &["--renderer", "povray", "--povray", fake.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(4), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("frame 1002 failed"), "{err}");
    assert!(failing.join("frame.1001.exr").is_file() && failing.join("frame.1003.exr").is_file());
    assert!(!failing.join("frame.1002.exr").exists());
    assert!(std::fs::read_to_string(failing.join("logs/1002.log")).unwrap().contains("broken"));
}

#[test]
fn a_slurm_job_array_renders_every_frame_once_in_any_order() {
    let dir = tempfile::tempdir().unwrap();
    let asset = bound_plant(dir.path());
    let farm = dir.path().join("farm");
    let script = dir.path().join("render.sh");
    let a = asset.to_str().unwrap();
    let common = [
        "--renderer",
        "povray",
        "--camera",
        "turntable",
        "--frames",
        "1001-1005",
        "--resolution",
        "64x48",
        "--spp",
        "1",
    ];
    let mut args = vec!["render", a];
    args.extend_from_slice(&common);
    args.extend_from_slice(&[
        "--chunk",
        "2",
        "--out",
        farm.to_str().unwrap(),
        "--emit-jobs",
        "slurm",
        script.to_str().unwrap(),
    ]);
    ok(&windcap(&args));
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("#SBATCH --array=0-2"), "{text}");
    let mut rendered = 0;
    for task in ["2", "0", "1", "0"] {
        let out = std::process::Command::new("bash").arg(&script).env("SLURM_ARRAY_TASK_ID", task).output().unwrap();
        ok(&out);
        let line = String::from_utf8_lossy(&out.stdout).into_owned();
        rendered +=
            line.split(" rendered").next().and_then(|s| s.rsplit(' ').next()).unwrap().parse::<usize>().unwrap();
    }
    assert_eq!(rendered, 5, "every frame rendered exactly once");
    for code in 1001..=1005 {
        assert!(farm.join(format!("frame.{code}.exr")).is_file());
    }
    // Chunks rendered apart make the same orbit as one batch.
    let whole = dir.path().join("whole");
    let mut args = vec!["render", a];
    args.extend_from_slice(&common);
    args.extend_from_slice(&["--out", whole.to_str().unwrap()]);
    ok(&windcap(&args));
    for code in [1002, 1005] {
        let (_, _, x) = alpha(&farm.join(format!("frame.{code}.exr")));
        let (_, _, y) = alpha(&whole.join(format!("frame.{code}.exr")));
        let differ = x.iter().zip(&y).filter(|(p, q)| (**p - **q).abs() > 1e-3).count();
        assert_eq!(differ, 0, "frame {code}");
    }
    let out = windcap(&[
        "render",
        a,
        "--renderer",
        "povray",
        "--frames",
        "1001-1005",
        "--chunk",
        "2",
        "--chunk-index",
        "3",
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("chunk 3 of 3"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_batch_killed_midway_finishes_on_a_rerun_without_rendering_a_frame_twice() {
    let dir = tempfile::tempdir().unwrap();
    let asset = bound_plant(dir.path());
    let out = dir.path().join("k");
    let args = [
        "render",
        asset.to_str().unwrap(),
        "--renderer",
        "povray",
        "--frames",
        "1001-1006",
        "--resolution",
        "96x72",
        "--spp",
        "4",
        "--jobs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_windcap"))
        .args(args)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    while !out.join("frame.1002.exr").is_file() {
        assert!(started.elapsed().as_secs() < 60, "no frame rendered");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done: Vec<i64> = (1001..=1006).filter(|c| out.join(format!("frame.{c}.exr")).is_file()).collect();
    assert!(done.len() < 6, "the batch was killed before it finished");
    // Every finished frame is whole: it reads back.
    for c in &done {
        read_rgba_exr(&out.join(format!("frame.{c}.exr"))).unwrap();
    }
    let stamps: Vec<_> = done
        .iter()
        .map(|c| std::fs::metadata(out.join(format!("frame.{c}.exr"))).unwrap().modified().unwrap())
        .collect();
    let rerun = windcap(&args[..]);
    ok(&rerun);
    let text = String::from_utf8_lossy(&rerun.stdout);
    assert!(text.contains(&format!("{} rendered, {} already complete", 6 - done.len(), done.len())), "{text}");
    for (c, t) in done.iter().zip(stamps) {
        assert_eq!(
            std::fs::metadata(out.join(format!("frame.{c}.exr"))).unwrap().modified().unwrap(),
            t,
            "frame {c} rendered twice"
        );
    }
    assert!((1001..=1006).all(|c| out.join(format!("frame.{c}.exr")).is_file()));
}

#[test]
fn a_patch_renders_with_every_plant_in_frame() {
    let dir = tempfile::tempdir().unwrap();
    let plant = bound_plant(dir.path());
    let patch = dir.path().join("p/patch.usda");
    let d = |p: &Path| p.to_str().unwrap().to_string();
    ok(&windcap(&["scatter", &d(&plant), "--count", "4", "--area", "1.5x1.5", "--seed", "3", "--out", &d(&patch)]));
    let out = dir.path().join("r");
    ok(&windcap(&[
        "render",
        &d(&patch),
        "--renderer",
        "povray",
        "--camera",
        "overview",
        "--frames",
        "1001-1002",
        "--resolution",
        "96x72",
        "--spp",
        "4",
        "--discard-scenes",
        "--out",
        &d(&out),
    ]));
    assert!(!out.join("scenes/1001").exists(), "--discard-scenes removes a rendered frame's scene");
    let asset = read_asset(&patch).unwrap();
    assert_eq!(asset.plants.len(), 4);
    // Each instance plays the plant at its offset, or, with a sway strength of its own, its own
    // animation, not the plant's.
    let single = read_asset(&plant).unwrap();
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(patch.with_extension("json")).unwrap()).unwrap();
    let mut compared = 0;
    for (p, i) in asset.plants.iter().zip(plan["instances"].as_array().unwrap()) {
        let own = i["strength"].as_f64().unwrap() != 1.0;
        let theirs = &single.plants[0].skeleton.local[3 + i["time_offset"].as_u64().unwrap() as usize];
        // Where the instance has the plant's default level of detail, the poses are comparable.
        let ours = &p.skeleton.local[3];
        if ours.len() == theirs.len() {
            compared += 1;
            let largest =
                ours.iter().zip(theirs).map(|(a, b)| (a.matrix() - b.matrix()).abs().max()).fold(0.0, f64::max);
            match own {
                true => assert!(largest > 1e-9, "{} plays the plant's own animation", p.prim),
                false => assert!(largest < 1e-6, "{} does not play the plant at its offset", p.prim),
            }
        }
    }
    assert!(compared > 0);
    let (lo, hi) = asset.clip_bounds();
    for (k, code) in [1001, 1002].into_iter().enumerate() {
        let camera = camera_for(CameraMove::Overview, lo, hi, k, 2, 96, 72);
        let (w, h, a) = alpha(&out.join(format!("frame.{code}.exr")));
        for plant in &asset.plants {
            let (mut x0, mut y0, mut x1, mut y1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for p in plant.deform(k).iter().flatten() {
                let (x, y) = camera.project(&Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)).unwrap();
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
            assert!(x0 >= 0.0 && y0 >= 0.0 && x1 <= w as f64 && y1 <= h as f64, "{} leaves the frame", plant.prim);
            let (mut covered, mut pixels) = (0, 0);
            for y in (y0.floor() as usize)..(y1.ceil() as usize).min(h) {
                for x in (x0.floor() as usize)..(x1.ceil() as usize).min(w) {
                    pixels += 1;
                    covered += (a[y * w + x] > 0.5) as usize;
                }
            }
            println!("{} frame {code}: {covered} of {pixels} pixels of its box covered", plant.prim);
            assert!(covered * 5 > pixels, "{} is not seen in frame {code}", plant.prim);
        }
    }
}

/// The Slurm script once rebuilt its tasks' command line by hand and dropped
/// `--scene-template`: every farm task rendered with windcap's own template.
#[test]
fn regression_a_farm_render_uses_the_users_scene_template() {
    let dir = tempfile::tempdir().unwrap();
    let asset = bound_plant(dir.path());
    let template = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/povray.pov")).unwrap();
    let mine = dir.path().join("mine.pov");
    std::fs::write(&mine, template.replace("ambient 0.35", "ambient 0.9")).unwrap();
    let (farm, script) = (dir.path().join("farm"), dir.path().join("render.sh"));
    ok(&windcap(&[
        "render",
        asset.to_str().unwrap(),
        "--renderer",
        "povray",
        "--frames",
        "1001-1002",
        "--resolution",
        "32x24",
        "--spp",
        "1",
        "--scene-template",
        mine.to_str().unwrap(),
        "--out",
        farm.to_str().unwrap(),
        "--emit-jobs",
        "slurm",
        script.to_str().unwrap(),
    ]));
    let task = std::process::Command::new("bash").arg(&script).env("SLURM_ARRAY_TASK_ID", "0").output().unwrap();
    ok(&task);
    let scene = std::fs::read_to_string(farm.join("scenes/1001/scene.pov")).unwrap();
    assert!(scene.contains("ambient 0.9"), "the farm task rendered with windcap's template");
}

/// A card facing the camera, `side` metres square about the z axis in the plane z = `z`, UVs
/// from (0, 0) at its lower left to (1, 1) at its upper right.
fn card(name: &str, z: f32, side: f32, look: windcap::render::scene::Look) -> windcap::render::scene::SceneMesh {
    let a = side / 2.0;
    windcap::render::scene::SceneMesh {
        name: name.into(),
        points: vec![[-a, -a, z], [a, -a, z], [a, a, z], [-a, a, z]],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
        look,
    }
}

/// Where the texture's cut-out keeps the card: a Γ, the left column and the top row of the
/// image, so that a texture turned or mirrored either way shows.
fn kept(u: f64, v: f64) -> bool {
    (0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v) && (u < 0.35 || v > 0.7)
}

#[test]
fn both_renderers_cut_leaf_cards_out_where_the_texture_says_and_light_passes_the_cut_out() {
    use windcap::mesh::{AlphaMode, Material, OpacityTexture};
    use windcap::render::mitsuba::Mitsuba;
    use windcap::render::povray::PovRay;
    use windcap::render::renderer::{Renderer, render_scene};
    use windcap::render::scene::{Camera, Scene};
    let dir = tempfile::tempdir().unwrap();
    // The card's RGBA texture: green where kept, alpha 0 elsewhere; row 0 is the image's top.
    let n = 64u32;
    let texture = dir.path().join("card.png");
    image::RgbaImage::from_fn(n, n, |x, y| {
        let (u, v) = ((x as f64 + 0.5) / n as f64, 1.0 - (y as f64 + 0.5) / n as f64);
        if kept(u, v) { image::Rgba([60, 160, 50, 255]) } else { image::Rgba([255, 0, 255, 0]) }
    })
    .save(&texture)
    .unwrap();
    let leaf = Material {
        name: "leaf".into(),
        base_color_texture: Some(texture.clone().into()),
        opacity_texture: Some(OpacityTexture::BaseColorAlpha),
        alpha_mode: AlphaMode::Mask { cutoff: 0.5 },
        double_sided: true,
        ..Material::default()
    };
    let wall = Material { name: "wall".into(), base_color: [0.7; 3], ..Material::default() };
    let looks =
        windcap::render::looks::prepare_looks(&[(&leaf, true), (&wall, true)], &dir.path().join("textures")).unwrap();
    let (w, h) = (128usize, 128usize);
    let camera = Camera {
        origin: Vector3::new(0.0, 0.0, 3.0),
        target: Vector3::zeros(),
        up: Vector3::y(),
        fov_x_deg: 30.0,
        width: w,
        height: h,
    };
    // The truth: each pixel centre's ray met with the card's plane, the texture's rule there.
    let tan = (15f64).to_radians().tan();
    let on_card = |x: usize, y: usize, z: f64| {
        let nx = (x as f64 + 0.5) / (0.5 * w as f64) - 1.0;
        let ny = (0.5 * h as f64 - y as f64 - 0.5) / (0.5 * w as f64);
        let t = (3.0 - z) / 1.0;
        (nx * tan * t + 0.5, ny * tan * t + 0.5)
    };
    let truth: Vec<bool> = (0..w * h)
        .map(|i| {
            let (u, v) = on_card(i % w, i / w, 0.0);
            kept(u, v)
        })
        .collect();
    let iou = |a: &[bool], b: &[bool]| {
        let both = a.iter().zip(b).filter(|(x, y)| **x && **y).count() as f64;
        both / a.iter().zip(b).filter(|(x, y)| **x || **y).count() as f64
    };
    let scene = |meshes| Scene {
        camera,
        // The sun behind the camera: a cut-out's shadow falls where the camera sees through it.
        sun_direction: Vector3::new(0.0, 0.0, 1.0),
        sun_irradiance: 2.5,
        sky_radiance: 0.6,
        spp: 16,
        meshes,
    };
    let renderers: [Box<dyn Renderer>; 2] =
        [Box::new(PovRay::default()), Box::new(Mitsuba { program: mitsuba(), ..Mitsuba::default() })];
    let mut silhouettes = Vec::new();
    for renderer in &renderers {
        let renderer = renderer.as_ref();
        let run = |meshes, name: &str| {
            let frame = dir.path().join(format!("{}_{name}", renderer.name()));
            std::fs::create_dir_all(&frame).unwrap();
            let (exr, _) = render_scene(renderer, &scene(meshes), &frame, &frame.join("log.txt")).unwrap();
            read_rgba_exr(&exr).unwrap().2
        };
        // The card alone: its silhouette against the truth.
        let px = run(vec![card("leaf", 0.0, 1.0, looks[0].clone())], "card");
        let silhouette: Vec<bool> = px.iter().map(|p| p[3] > 0.5).collect();
        let score = iou(&silhouette, &truth);
        println!("{}: cut-out card against the texture's truth, IoU {score:.3}", renderer.name());
        assert!(score >= 0.95, "{}: {score}", renderer.name());
        // Before a wall: the wall seen through the cut-out is sunlit (the sun's rays pass the
        // cut-out too) about as brightly as where no card is in front of it.
        let px = run(vec![card("leaf", 0.0, 1.0, looks[0].clone()), card("wall", -0.3, 3.0, looks[1].clone())], "wall");
        let mean = |pick: &dyn Fn(usize, usize) -> bool| {
            let (mut sum, mut count) = (0.0, 0usize);
            for y in 0..h {
                for x in 0..w {
                    if pick(x, y) {
                        sum += px[y * w + x][1] as f64;
                        count += 1;
                    }
                }
            }
            sum / count.max(1) as f64
        };
        // Well inside the hole (the Γ's lower right), and the wall to the card's right.
        let through = mean(&|x, y| {
            let (u, v) = on_card(x, y, 0.0);
            (0.5..0.9).contains(&u) && (0.1..0.55).contains(&v)
        });
        let open = mean(&|x, y| {
            let (u, v) = on_card(x, y, 0.0);
            u > 1.1 && (0.1..0.9).contains(&v)
        });
        println!("{}: wall through the cut-out {through:.3}, in the open {open:.3}", renderer.name());
        assert!(through > 0.8 * open && open > 0.05, "{}: {through} against {open}", renderer.name());
        silhouettes.push(silhouette);
    }
    let between = iou(&silhouettes[0], &silhouettes[1]);
    println!("POV-Ray against Mitsuba on the cut-out card: IoU {between:.3}");
    assert!(between >= 0.95, "{between}");
}

#[test]
fn assembling_a_farms_frames_names_the_missing_ones_and_a_chunk_leaves_the_sheet_to_it() {
    let dir = tempfile::tempdir().unwrap();
    let asset = bound_plant(dir.path());
    let out = dir.path().join("r");
    let tiny = ["--renderer", "povray", "--resolution", "32x24", "--spp", "1"];
    // One chunk of two frames, as a farm task: it writes no contact sheet.
    let chunk = [&tiny[..], &["--frames", "1001-1004", "--chunk", "2", "--chunk-index", "0"]].concat();
    ok(&windcap(&[&["render", asset.to_str().unwrap(), "--out", out.to_str().unwrap()][..], &chunk].concat()));
    assert!(out.join("frame.1002.exr").is_file() && !out.join("contact_sheet.png").exists());
    let assemble = |frames: &str| {
        windcap(&["render", asset.to_str().unwrap(), "--assemble", "--frames", frames, "--out", out.to_str().unwrap()])
    };
    let missing = assemble("1001-1004");
    assert_eq!(missing.status.code(), Some(4));
    let said = crate::common::stderr(&missing);
    assert!(
        said.contains("2 of 4 frames failed") && said.contains("frame 1003") && said.contains("frame 1004"),
        "{said}"
    );
    ok(&assemble("1001-1002"));
    assert!(out.join("contact_sheet.png").is_file());
}

//! Hardening: runs killed at any moment leave whole outputs or none and finish on a re-run; a
//! full disk gives a clear error and no partial file; outputs are the same bytes with one
//! thread and with all of them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use crate::common::{ok, stderr};

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_windcap"))
}

/// Every file under `dir` (relative path -> bytes), leaving out the renderer's own working
/// files and logs (`scenes/`, `logs/`), which are not outputs.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    if !dir.exists() {
        return out;
    }
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            if rel.components().any(|c| c.as_os_str() == "scenes" || c.as_os_str() == "logs") {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else if rel.file_name().is_some_and(|n| n == "profile.json") {
                // Timings differ run by run: the file is compared by being whole.
                let bytes = std::fs::read(&p).unwrap();
                let profile: serde_json::Value =
                    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{} is not whole: {e}", p.display()));
                assert_eq!(profile["format"], "windcap-profile", "{}", p.display());
                out.insert(rel, b"a whole profile".to_vec());
            } else {
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// A small shot (160x120, 16 frames) and a small target mesh in `dir`.
fn inputs(dir: &Path) {
    let d = |p: &str| dir.join(p).to_str().unwrap().to_string();
    ok(&exe()
        .args(["synth", "--out", &d("s"), "--width", "160", "--height", "120", "--frames", "16"])
        .args(["--background-frames", "4"])
        .output()
        .unwrap());
    ok(&exe().args(["synth-mesh", "--out", &d("m"), "--triangles", "3000", "--levels", "3"]).output().unwrap());
}

/// The three long-running commands, writing into `out`.
fn commands(dir: &Path, out: &Path) -> Vec<(&'static str, Vec<String>)> {
    let d = |p: &str| dir.join(p).to_str().unwrap().to_string();
    let o = |p: &str| out.join(p).to_str().unwrap().to_string();
    let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    vec![
        (
            "extract",
            v(&["extract", &d("s/frames"), "--background", &d("s/background"), "--out", &o("x")])
                .into_iter()
                .chain(v(&["--features", "40", "--groups", "3", "--lod", "2", "--start-frame", "1001"]))
                .collect(),
        ),
        (
            "bind",
            v(&["bind", "--skeleton", &o("x/skeleton.usda"), "--mesh", &d("m/shrub.glb"), "--out", &o("b/plant.usda")])
                .into_iter()
                .chain(v(&["--gltf", &o("b/plant.glb"), "--bake-frames", "0,5,10", "--rigid-parts"]))
                .collect(),
        ),
        (
            "render",
            v(&["render", &o("b/plant.usda"), "--renderer", "povray", "--frames", "1001-1006", "--resolution"])
                .into_iter()
                .chain(v(&["64x48", "--spp", "2", "--out", &o("r")]))
                .collect(),
        ),
    ]
}

#[test]
fn killed_runs_leave_whole_outputs_or_none_and_a_rerun_completes() {
    let dir = tempfile::tempdir().unwrap();
    inputs(dir.path());
    // The reference run writes where the killed runs will (its outputs record the command
    // line), then moves aside.
    let reference = dir.path().join("ref");
    let killed = dir.path().join("killed");
    let mut durations = Vec::new();
    for (_, args) in commands(dir.path(), &killed) {
        let started = Instant::now();
        ok(&exe().args(&args).output().unwrap());
        durations.push(started.elapsed());
    }
    std::fs::rename(&killed, &reference).unwrap();
    let want = files(&reference);
    for (k, (name, args)) in commands(dir.path(), &killed).into_iter().enumerate() {
        // Kills late in the command's run, where it writes, each on what the one before left:
        // three before it has ever finished, three over its previous complete outputs.
        for (step, fraction) in [0.5, 0.8, 0.95, 0.6, 0.9, 0.98].into_iter().enumerate() {
            if step == 3 {
                ok(&exe().args(&args).output().unwrap());
            }
            let mut child = exe()
                .args(&args)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(durations[k].mul_f64(fraction));
            let _ = child.kill();
            let _ = child.wait();
            let mut whole = 0;
            for (rel, bytes) in files(&killed) {
                let file = rel.file_name().unwrap().to_string_lossy().to_string();
                // A complete file may sit under a hidden name between being linked and renamed.
                if file.starts_with(".windcap-") {
                    continue;
                }
                let expected = want.get(&rel).unwrap_or_else(|| panic!("{name}: {} is not an output", rel.display()));
                assert!(bytes == *expected, "{name} killed at step {step}: {} is partial", rel.display());
                whole += 1;
            }
            println!("{name} killed at {fraction} of its run: {whole} whole outputs, none partial");
        }
        // A re-run completes.
        ok(&exe().args(&args).output().unwrap());
    }
    let got = files(&killed);
    let leftovers: Vec<_> = got.keys().filter(|p| p.to_string_lossy().contains(".windcap-")).collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    assert_eq!(got.keys().collect::<Vec<_>>(), want.keys().collect::<Vec<_>>());
    for (rel, bytes) in &want {
        assert!(got[rel] == *bytes, "{} differs after the re-run", rel.display());
    }
}

#[test]
fn a_full_disk_is_reported_and_leaves_no_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    inputs(dir.path());
    let out = dir.path().join("full");
    let (_, args) = commands(dir.path(), &out).remove(0);
    // 16 KiB is room for the small files, not for tracks.json.
    let line = "ulimit -f 16; exec \"$0\" \"$@\"";
    let run = Command::new("sh").arg("-c").arg(line).arg(env!("CARGO_BIN_EXE_windcap")).args(&args).output().unwrap();
    assert_eq!(run.status.code(), Some(5), "{}", stderr(&run));
    assert!(stderr(&run).contains("the disk is full, or a quota or file-size limit is reached"), "{}", stderr(&run));
    let limit = 16 * 1024;
    for (rel, bytes) in files(&out) {
        assert!(bytes.len() <= limit, "{} is larger than the limit allows", rel.display());
        assert!(!rel.to_string_lossy().contains(".windcap-"), "{} left behind", rel.display());
    }
    assert!(!out.join("x/tracks.json").exists(), "tracks.json would not fit: none may be left");
}

#[test]
fn one_thread_and_all_threads_give_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    inputs(dir.path());
    let mut runs = Vec::new();
    for (label, threads) in [("one", Some("1")), ("all", None), ("again", None)] {
        // Every run writes into one folder (its outputs record the command line), moved aside.
        let run = dir.path().join("run");
        let out = dir.path().join(label);
        for (_, args) in commands(dir.path(), &run) {
            let mut c = exe();
            c.args(&args);
            match threads {
                Some(n) => c.env("RAYON_NUM_THREADS", n),
                None => c.env_remove("RAYON_NUM_THREADS"),
            };
            ok(&c.output().unwrap());
        }
        std::fs::rename(&run, &out).unwrap();
        // The render's scene files too: what each renderer was given (its own outputs and
        // logs, which carry timings, left out).
        let mut all = files(&out);
        for frame in std::fs::read_dir(out.join("r/scenes")).unwrap() {
            for f in std::fs::read_dir(frame.unwrap().path()).unwrap() {
                let p = f.unwrap().path();
                if p.extension().is_some_and(|e| e == "pov" || e == "inc") {
                    all.insert(p.strip_prefix(&out).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
                }
            }
        }
        runs.push(all);
    }
    assert!(runs[0].keys().any(|k| k.extension().is_some_and(|e| e == "pov")));
    for other in &runs[1..] {
        assert_eq!(runs[0].keys().collect::<Vec<_>>(), other.keys().collect::<Vec<_>>());
        for (rel, bytes) in &runs[0] {
            assert!(other[rel] == *bytes, "{} differs between runs", rel.display());
        }
    }
}

/// Reads `path` with the reader for its kind; panics only if the reader does.
fn read_any(kind: &str, path: &Path) -> Result<(), windcap::Error> {
    match kind {
        "image" => windcap::footage::read_image(path).map(drop),
        "tracks" => windcap::track::read_tracks(path).map(drop),
        "hierarchy" => windcap::cluster::hierarchy::read_hierarchy(path).map(drop),
        "skeleton" => windcap::model::json::read_skeleton_json(path).map(drop),
        "edits" => windcap::skeleton::plane_edits::read_plane_edits(path).map(drop),
        "usd" => {
            windcap::mesh::read_mesh(path).map(drop).and(windcap::render::asset::read_asset(path).map(drop).or(Ok(())))
        }
        _ => unreachable!("a kind of this test"),
    }
}

/// Truncations, flipped bytes and changed counts (every number in a text file nudged) of each
/// file windcap reads besides meshes (tests/mesh.rs has theirs): each read gives a result or
/// an error naming the file, never a panic.
#[test]
fn mutated_images_json_and_usd_only_ever_give_errors() {
    use rand::{RngExt, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    crate::common::small_skeleton(dir.path(), 20, &[]);
    ok(&exe().args(["synth-mesh", "--out", &d("m"), "--triangles", "1000", "--levels", "2"]).output().unwrap());
    // A bound plant that stands alone, for both USD readers.
    ok(&exe()
        .args(["bind", "--skeleton", &d("k/skeleton.usda"), "--mesh", &d("m/shrub.glb"), "--out", &d("b/plant.usda")])
        .arg("--flatten")
        .output()
        .unwrap());
    let frame = image::open(dir.path().join("s/frames/frame.0000.png")).unwrap();
    frame.to_rgb8().save(dir.path().join("frame.jpg")).unwrap();
    let rgba: Vec<[f32; 4]> = frame.to_rgba32f().pixels().map(|p| p.0).collect();
    windcap::footage::write_rgba_exr(&dir.path().join("frame.exr"), 160, 120, &rgba).unwrap();
    std::fs::write(
        dir.path().join("edits.json"),
        r#"{"format": "windcap-plane-edits", "version": 1, "frame": 2, "edits": [{"joint": "trunk", "angle_deg": 30}]}"#,
    )
    .unwrap();
    let sources = [
        ("image", "s/frames/frame.0000.png", "png"),
        ("image", "frame.jpg", "jpg"),
        ("image", "frame.exr", "exr"),
        ("tracks", "t/tracks.json", "json"),
        ("hierarchy", "c/hierarchy.json", "json"),
        ("skeleton", "k/skeleton.json", "json"),
        ("edits", "edits.json", "json"),
        ("usd", "m/shrub.usda", "usda"),
        ("usd", "b/plant.usda", "usda"),
    ];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(29);
    let work = dir.path().join("mutated");
    std::fs::create_dir_all(&work).unwrap();
    for (kind, source, ext) in sources {
        let original = std::fs::read(dir.path().join(source)).unwrap();
        let path = work.join(format!("input.{ext}"));
        std::fs::write(&path, &original).unwrap();
        assert!(read_any(kind, &path).is_ok(), "{source} reads as it is");
        let text = std::str::from_utf8(&original).is_ok();
        let (mut refused, mut read) = (0, 0);
        for trial in 0..60 {
            let mut bytes = original.clone();
            match trial % 3 {
                0 => bytes.truncate(rng.random_range(0..bytes.len())),
                1 => {
                    for _ in 0..1 + trial % 5 {
                        let i = rng.random_range(0..bytes.len());
                        bytes[i] = rng.random();
                    }
                }
                // Counts and indices changed: a digit of a text file made another, or a binary
                // file's 32-bit word made huge.
                _ if text => {
                    let digits: Vec<usize> = (0..bytes.len()).filter(|&i| bytes[i].is_ascii_digit()).collect();
                    for _ in 0..3 {
                        let i = digits[rng.random_range(0..digits.len())];
                        bytes[i] = b'0' + rng.random_range(0..10u8);
                    }
                    if trial % 2 == 0 {
                        let i = digits[rng.random_range(0..digits.len())];
                        bytes.splice(i..i, b"99999".iter().copied());
                    }
                }
                _ => {
                    let i = rng.random_range(0..bytes.len().saturating_sub(4)) & !3;
                    bytes[i..i + 4].copy_from_slice(&u32::MAX.to_le_bytes());
                }
            }
            std::fs::write(&path, &bytes).unwrap();
            let outcome = std::panic::catch_unwind(|| read_any(kind, &path))
                .unwrap_or_else(|_| panic!("{source}, trial {trial}: the reader panicked"));
            match outcome {
                Ok(()) => {
                    // A file cut short loses what its format promises at its end (a JSON
                    // file's closing brackets, a USD file's closing braces, an image's data):
                    // it must never read as if whole.
                    let truncated = trial % 3 == 0 && bytes.len() < original.len();
                    assert!(!truncated, "{source}, trial {trial}: cut to {} bytes, still read", bytes.len());
                    read += 1;
                }
                Err(e) => {
                    let named = e.to_string().contains(&format!("input.{ext}"))
                        || (kind == "skeleton" && e.to_string().contains("input.json"));
                    assert!(named, "{source}, trial {trial}: the error does not name the file: {e}");
                    refused += 1;
                }
            }
        }
        println!("{source}: {refused} of 60 mutated files refused, {read} still readable");
        assert_eq!(refused + read, 60);
    }
}

/// Found by the `image` fuzz target: an OpenEXR header claiming a data window of 152 GB of
/// pixels made windcap allocate them before reading any, and abort.
#[test]
fn regression_fuzz_exr_header_claiming_152_gb_is_refused_before_allocating() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz/exr-header-claims-152-gb.exr");
    let e = windcap::footage::read_image(&path).unwrap_err().to_string();
    assert!(e.contains("exr-header-claims-152-gb.exr") && e.contains("more than windcap reads"), "{e}");
    let e = windcap::footage::read_rgba_exr(&path).unwrap_err().to_string();
    assert!(e.contains("more than windcap reads"), "{e}");
}

/// Found by the `usd` fuzz target: a damaged plant file whose shader connection swallowed
/// lines of point data up to the next `>`, so the "path" it names ran on for 20 kB. Composing
/// the prim of such a path took openusd minutes. windcap follows only paths in USD's own
/// spelling: the file reads in a moment, the leaves keep no texture from the damaged line.
#[test]
fn regression_fuzz_usd_connection_swallowing_data_is_not_followed() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz/usd-connection-swallowing-data.usda");
    // A watchdog, so a regression fails here instead of hanging the suite.
    let (sent, received) = std::sync::mpsc::channel();
    let reader = path.clone();
    std::thread::spawn(move || sent.send(windcap::mesh::read_mesh(&reader)));
    let model = received
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("reading the damaged USD file did not finish in a minute")
        .unwrap();
    let leaf = model
        .meshes
        .iter()
        .find(|m| m.name.contains("leaf"))
        .unwrap_or_else(|| panic!("no leaf among {:?}", model.meshes.iter().map(|m| &m.name).collect::<Vec<_>>()));
    let material = leaf.material.as_ref().expect("leaf1 keeps its bound material");
    assert_eq!(material.name, "leaf");
    assert!(material.base_color_texture.is_none(), "{:?}", material.base_color_texture);
}

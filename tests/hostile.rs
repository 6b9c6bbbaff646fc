//! Hostile input (issue #17), through the real binary: every class gives the
//! documented exit code and a message with its position, leaves no output
//! behind, and stays within time (and, where memory is the attack, under a
//! `ulimit -v`). Regression files live in `corpus/regression/`; the rest are
//! generated here.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use prim::model::{Model, PrimType, Primitive, RecordStorage};

const PRIM: &str = env!("CARGO_BIN_EXE_prim");

fn regression(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/regression")).join(name)
}

/// Exit code of the `ulimit -v` wrapper when the shell cannot set the limit:
/// the test fails then instead of running unbounded.
const NO_ULIMIT: i32 = 97;

/// `program args…`, under `ulimit -v kib` when given (through `sh`, so the
/// limit applies to the program alone and a memory regression fails with an
/// allocation error instead of swapping).
fn command(program: &str, args: &[&str], ulimit_kib: Option<u64>) -> Command {
    let Some(kib) = ulimit_kib else {
        let mut c = Command::new(program);
        c.args(args);
        return c;
    };
    let mut script = format!("ulimit -v {kib} || exit {NO_ULIMIT}; exec \"$0\"");
    for i in 1..=args.len() {
        script.push_str(&format!(" \"${i}\""));
    }
    let mut c = Command::new("sh");
    c.arg("-c")
        .arg(script)
        .arg(program)
        .args(args)
        // Fewer malloc arenas keep the virtual size near what is used.
        .env("MALLOC_ARENA_MAX", "2")
        .env("RAYON_NUM_THREADS", "2");
    c
}

/// Runs `prim args…` under `ulimit -v kib` (when given), returning the output
/// and the wall time; fails the test past `max_seconds`.
fn run(args: &[&str], ulimit_kib: Option<u64>, max_seconds: u64) -> Output {
    let start = Instant::now();
    let out = command(PRIM, args, ulimit_kib).output().expect("run prim");
    assert_ne!(
        out.status.code(),
        Some(NO_ULIMIT),
        "`ulimit -v` failed: {}",
        stderr(&out)
    );
    let took = start.elapsed();
    assert!(
        took < Duration::from_secs(max_seconds),
        "prim {args:?} took {took:?} (> {max_seconds} s)"
    );
    out
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts exit code 2 and that stderr names every `needle`.
fn assert_error(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks `{n}`: {e}");
    }
    assert!(!e.contains("panicked"), "{e}");
}

/// The names in `dir` (sorted), to prove nothing was left behind.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn tsdf_args<'a>(mesh: &'a str, out: &'a str) -> Vec<&'a str> {
    vec!["tsdf", mesh, "-o", out, "--resolution", "8"]
}

fn sphere(r: f32) -> Primitive {
    Primitive::new(PrimType::Superellipsoid, [r; 3], [1.0, 1.0], [0.0; 3], [0.0; 3]).unwrap()
}

fn write_prim(path: &Path, model: &Model) {
    prim::io::write_model(path, model, &prim::io::WriteOptions::DEFAULT).unwrap();
}

/// The memory-sensitive tests below rely on the wrapper: prove that the
/// program it starts has the address-space limit, and that the limit bites.
#[cfg(target_os = "linux")]
#[test]
fn ulimit_wrapper_limits_the_address_space() {
    let o = command("cat", &["/proc/self/limits"], Some(1 << 20)).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let limits = String::from_utf8_lossy(&o.stdout);
    let line = limits.lines().find(|l| l.starts_with("Max address space")).unwrap();
    assert!(line.contains(&(1u64 << 30).to_string()), "{line}");
    // One 256 MiB buffer (`dd bs=256M`) cannot be allocated under a 64 MiB limit.
    let o = command(
        "sh",
        &["-c", "dd if=/dev/zero bs=256M count=1 of=/dev/null"],
        Some(64 << 10),
    )
    .output()
    .unwrap();
    assert_ne!(
        o.status.code(),
        Some(0),
        "a 256 MiB buffer under a 64 MiB limit: {}",
        stderr(&o)
    );
}

// 1. glTF resources outside the model.
#[test]
fn r17_1_gltf_resources_stay_inside_the_model_folder() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("model");
    std::fs::create_dir(&sub).unwrap();
    // The file a `..` URI would reach exists, so only the policy refuses it.
    std::fs::write(dir.path().join("outside.bin"), [0u8; 36]).unwrap();
    for name in [
        "gltf-uri-dotdot.gltf",
        "gltf-uri-percent-dotdot.gltf",
        "gltf-uri-absolute.gltf",
    ] {
        let g = sub.join(name);
        std::fs::copy(regression(name), &g).unwrap();
        let out = sub.join("out.npy");
        let o = run(
            &tsdf_args(g.to_str().unwrap(), out.to_str().unwrap()),
            Some(1 << 20),
            20,
        );
        assert_error(&o, &["buffers[0].uri", "--allow-outside-resources"]);
        assert!(!out.exists(), "{name}: output written");
    }
    // With the flag, the `..` buffer is read (36 bytes of zeros: one zero-area
    // triangle, refused as such, so the read itself got through).
    let g = sub.join("gltf-uri-dotdot.gltf");
    let out = sub.join("out.npy");
    let mut args = tsdf_args(g.to_str().unwrap(), out.to_str().unwrap());
    args.push("--allow-outside-resources");
    let o = run(&args, None, 20);
    assert_error(&o, &["zero area"]);
    // --resource-root moves the root up: the same file is then inside it.
    let root = dir.path().to_str().unwrap();
    let mut args = tsdf_args(g.to_str().unwrap(), out.to_str().unwrap());
    args.extend(["--resource-root", root]);
    let o = run(&args, None, 20);
    assert!(!stderr(&o).contains("buffers[0].uri `"), "{}", stderr(&o));
}

#[cfg(unix)]
#[test]
fn r17_1_gltf_buffer_fifo_and_symlink_to_device_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.bin");
    let ok = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(ok.success());
    std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero.bin")).unwrap();
    for uri in ["fifo.bin", "zero.bin"] {
        let text = std::fs::read_to_string(regression("gltf-uri-dotdot.gltf"))
            .unwrap()
            .replace("../outside.bin", uri);
        let g = dir.path().join("m.gltf");
        std::fs::write(&g, text).unwrap();
        let out = dir.path().join("o.npy");
        // A FIFO with no writer would block forever on open: the bound is the test.
        let o = run(
            &tsdf_args(g.to_str().unwrap(), out.to_str().unwrap()),
            Some(1 << 20),
            20,
        );
        assert_error(&o, &["buffers[0].uri"]);
        assert!(!out.exists());
    }
}

// 2. 64-bit offset arithmetic.
#[test]
fn r17_2_offsets_near_2_pow_64_are_errors_not_panics() {
    for (name, says) in [
        ("gltf-view-offset-overflow.gltf", "overflows 64 bits"),
        ("gltf-view-length-overflow.gltf", "overflows 64 bits"),
        ("gltf-accessor-offset-overflow.gltf", "overflows 64 bits"),
        ("gltf-sparse-offset-overflow.gltf", "overflows 64 bits"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.npy");
        let g = regression(name);
        let o = run(&tsdf_args(g.to_str().unwrap(), out.to_str().unwrap()), None, 20);
        assert_error(&o, &["accessors[0]", says]);
        assert_eq!(listing(dir.path()), Vec::<String>::new());
    }
}

// 3. Exponential node DAG.
#[test]
fn r17_3_node_dag_is_counted_before_it_is_expanded() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.npy");
    let g = regression("gltf-node-dag.gltf");
    let o = run(
        &tsdf_args(g.to_str().unwrap(), out.to_str().unwrap()),
        Some(1 << 20),
        10,
    );
    assert_error(&o, &["nodes", "instances", "exceeds the limit"]);
    assert!(!out.exists());
}

// 4. Export: output budget, GLB length, streaming.
#[test]
fn r17_4_export_of_many_spheres_is_refused_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    // 30,000 spheres in 4 KB (a GLB over 4 GiB), and the second file,
    // 10⁶ spheres in ~130 KB (7–8 GB before the counting pass): both refused
    // in a 1 GiB address space, nothing written.
    for (n, max_len) in [(30_000, 8192), (1_000_000, 200_000)] {
        let input = dir.path().join("spheres.prim");
        let mut model = Model::new(vec![sphere(0.5); n]);
        model.set_storage(RecordStorage::Deflate);
        write_prim(&input, &model);
        drop(model);
        assert!(std::fs::metadata(&input).unwrap().len() < max_len, "a small file");
        for ext in ["glb", "stl", "obj", "gltf"] {
            let out = dir.path().join(format!("out.{ext}"));
            let o = run(
                &["export", input.to_str().unwrap(), "-o", out.to_str().unwrap()],
                Some(1 << 20),
                60,
            );
            assert_error(&o, &["record ", "output ", "exceeds the limit"]);
            assert_eq!(listing(dir.path()), vec!["spheres.prim".to_string()], "{n} {ext}");
        }
    }
    // A byte budget below what binary STL needs (84 + 50·t) is refused up front too.
    let small = dir.path().join("one.prim");
    write_prim(&small, &Model::new(vec![sphere(0.5)]));
    let out = dir.path().join("one.stl");
    let o = run(
        &[
            "export",
            small.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--max-output-bytes",
            "1000",
        ],
        None,
        20,
    );
    assert_error(&o, &["output bytes", "exceeds the limit 1000"]);
    assert!(!out.exists());
    // OBJ is text: counted while it streams, and the partial file is discarded.
    let out = dir.path().join("one.obj");
    let o = run(
        &[
            "export",
            small.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--max-output-bytes",
            "1000",
        ],
        None,
        20,
    );
    assert_error(&o, &["output bytes", "exceeds the limit 1000"]);
    assert_eq!(
        listing(dir.path()),
        vec!["one.prim".to_string(), "spheres.prim".to_string()]
    );
}

#[test]
fn r17_4_binary_stl_streams() {
    // 400 spheres are 2.5 M triangles, 125 MB of STL: buffered, the records
    // alone would not fit the address-space limit next to the binary.
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("s.prim");
    write_prim(&input, &Model::new(vec![sphere(0.5); 400]));
    let out = dir.path().join("s.stl");
    let o = run(
        &["export", input.to_str().unwrap(), "-o", out.to_str().unwrap()],
        Some(400 << 10),
        120,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let len = std::fs::metadata(&out).unwrap().len();
    assert_eq!(len, 84 + 50 * 400 * 6240);
}

// 5. Floods.
#[test]
fn r17_5_findings_are_capped_and_counted() {
    use prim::format::chunk::{data_start, ChunkEntry, ChunkKind};
    use prim::format::header::{Header, RECORD_SIZE};
    let n = 1_000_000u64;
    let records = prim::format::compressed::compress(&vec![0u8; 45 * n as usize]).unwrap();
    let mut table = Vec::new();
    ChunkEntry::for_data(ChunkKind::CompressedRecords, data_start(1), &records).encode(&mut table);
    let header = Header {
        major: 1,
        minor: 0,
        flags: 0,
        record_size: RECORD_SIZE,
        chunk_count: 1,
        primitive_count: n,
        table_crc: prim::format::crc32(&table),
    };
    let mut bytes = header.encode().to_vec();
    bytes.extend_from_slice(&table);
    bytes.extend_from_slice(&records);
    assert!(bytes.len() < 100_000, "{} bytes", bytes.len());
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("zeros.prim");
    std::fs::write(&f, &bytes).unwrap();
    for json in [false, true] {
        let mut args = vec!["validate", f.to_str().unwrap()];
        if json {
            args.push("--json");
        }
        let o = run(&args, Some(1 << 20), 60);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(o.stdout.len() < 2_000_000, "{} bytes of report", o.stdout.len());
        let text = String::from_utf8_lossy(&o.stdout);
        if json {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            let file = &v["files"][0];
            assert_eq!(file["findings"].as_array().unwrap().len(), 1000);
            assert!(file["dropped"].as_u64().unwrap() >= n - 1000);
        } else {
            assert!(text.contains("more finding(s) not shown"), "{text}");
        }
    }
}

#[cfg(unix)]
#[test]
fn r17_5_links_to_dev_zero_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["z.prim", "z.obj"] {
        std::os::unix::fs::symlink("/dev/zero", dir.path().join(name)).unwrap();
    }
    let p = dir.path().join("z.prim");
    for args in [vec!["validate", p.to_str().unwrap()], vec!["info", p.to_str().unwrap()]] {
        let o = run(&args, Some(1 << 20), 10);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
    }
    let obj = dir.path().join("z.obj");
    let out = dir.path().join("o.npy");
    let o = run(
        &tsdf_args(obj.to_str().unwrap(), out.to_str().unwrap()),
        Some(1 << 20),
        10,
    );
    assert_error(&o, &["not a regular file"]);
    // A batch's `--list` is an input too: bounded, regular files only.
    let list = dir.path().join("list.txt");
    std::os::unix::fs::symlink("/dev/zero", &list).unwrap();
    let outdir = dir.path().join("archive");
    let o = run(
        &[
            "import",
            "--list",
            list.to_str().unwrap(),
            "-o",
            outdir.to_str().unwrap(),
        ],
        Some(1 << 20),
        10,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a regular file"), "{}", stderr(&o));
}

// 6. Valid .prim, non-finite tessellation.
#[test]
fn r17_6_huge_cuboid_is_refused_not_written_as_inf() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("huge.prim");
    let cuboid = Primitive::new(PrimType::Cuboid, [3e38; 3], [0.1, 0.1], [0.0; 3], [0.3, 0.2, 0.1]).unwrap();
    write_prim(&input, &Model::new(vec![cuboid]));
    for ext in ["obj", "stl", "glb", "gltf"] {
        let out = dir.path().join(format!("out.{ext}"));
        let o = run(
            &["export", input.to_str().unwrap(), "-o", out.to_str().unwrap()],
            None,
            20,
        );
        assert_error(&o, &["record 0", "not finite"]);
        assert_eq!(listing(dir.path()), vec!["huge.prim".to_string()], "{ext}");
    }
}

// 7. One budget for the whole read.
#[test]
fn r17_7_sparse_only_accessor_is_over_the_read_budget() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.npy");
    let g = regression("gltf-sparse-only-huge.gltf");
    let o = run(
        &tsdf_args(g.to_str().unwrap(), out.to_str().unwrap()),
        Some(1 << 20),
        20,
    );
    assert_error(&o, &["read memory", "exceeds the limit"]);
    assert!(!out.exists());
}

#[test]
fn r17_7_obj_face_of_millions_of_corners_is_over_the_read_budget() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("face.obj");
    let mut text = String::from("v 0 0 0\nv 1 0 0\nv 0 1 0\nf");
    for _ in 0..25_000_000 / 3 {
        text.push_str(" 1 2 3");
    }
    text.push('\n');
    std::fs::write(&obj, text).unwrap();
    let out = dir.path().join("o.npy");
    let o = run(
        &tsdf_args(obj.to_str().unwrap(), out.to_str().unwrap()),
        Some(1 << 20),
        60,
    );
    assert_error(&o, &["line ", "read memory (OBJ parser tables", "exceeds the limit"]);
    assert!(!out.exists());
}

// 8. Two-file outputs.
#[test]
fn r17_8_two_file_outputs_are_all_or_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("one.prim");
    write_prim(&input, &Model::new(vec![sphere(0.5)]));
    // The .gltf target is a directory: its rename fails after the .bin is staged.
    std::fs::create_dir(dir.path().join("out.gltf")).unwrap();
    std::fs::write(dir.path().join("out.gltf/keep"), b"x").unwrap();
    let out = dir.path().join("out.gltf");
    let o = run(
        &["export", input.to_str().unwrap(), "-o", out.to_str().unwrap()],
        None,
        20,
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(
        listing(dir.path()),
        vec!["one.prim".to_string(), "out.gltf".to_string()]
    );
    // prim tsdf: the sidecar cannot be written, so the .npy is not left either.
    let mesh = common::corpus().join("broken/control_valid_box.obj");
    std::fs::create_dir(dir.path().join("grid.json")).unwrap();
    std::fs::write(dir.path().join("grid.json/keep"), b"x").unwrap();
    let npy = dir.path().join("grid.npy");
    let o = run(&tsdf_args(mesh.to_str().unwrap(), npy.to_str().unwrap()), None, 30);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!npy.exists(), "a .npy without its sidecar was left");
    assert_eq!(
        listing(dir.path()),
        vec!["grid.json".to_string(), "one.prim".to_string(), "out.gltf".to_string()]
    );
}

// 9. Outputs over inputs.
#[test]
fn r17_9_an_output_that_is_an_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("in.obj");
    std::fs::copy(common::corpus().join("broken/control_valid_box.obj"), &obj).unwrap();
    let before = std::fs::read(&obj).unwrap();
    let o = run(&tsdf_args(obj.to_str().unwrap(), obj.to_str().unwrap()), None, 20);
    assert_error(&o, &["is the input", "in.obj"]);
    assert_eq!(std::fs::read(&obj).unwrap(), before);
    // A glTF named model.json is the sidecar of -o model.npy.
    let gltf = dir.path().join("model.json");
    std::fs::copy(common::corpus().join("gltf/Box/Box.gltf"), &gltf).unwrap();
    let before = std::fs::read(&gltf).unwrap();
    let npy = dir.path().join("model.npy");
    let o = run(&tsdf_args(gltf.to_str().unwrap(), npy.to_str().unwrap()), None, 20);
    assert_error(&o, &["is the input", "model.json"]);
    assert_eq!(std::fs::read(&gltf).unwrap(), before);
    assert!(!npy.exists());
    // export: the output, or a .gltf's .bin, over the .prim input.
    let input = dir.path().join("m.prim");
    write_prim(&input, &Model::new(vec![sphere(0.5)]));
    let link = dir.path().join("m.obj");
    std::os::unix::fs::symlink(&input, &link).unwrap();
    let o = run(
        &["export", input.to_str().unwrap(), "-o", link.to_str().unwrap()],
        None,
        20,
    );
    assert_error(&o, &["is the input"]);
    assert!(prim::io::read_model(&input).is_ok());
}

// 10. Inside-out meshes.
#[test]
fn r17_10_inside_out_mesh_has_an_inside_and_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let src = std::fs::read_to_string(common::corpus().join("broken/control_valid_box.obj")).unwrap();
    // Reverse every face: the same closed box, wound inward.
    let flipped: String = src
        .lines()
        .map(|l| match l.strip_prefix("f ") {
            Some(rest) => format!("f {}\n", rest.split_whitespace().rev().collect::<Vec<_>>().join(" ")),
            None => format!("{l}\n"),
        })
        .collect();
    let obj = dir.path().join("inward.obj");
    std::fs::write(&obj, flipped).unwrap();
    let npy = dir.path().join("g.npy");
    let mut args = tsdf_args(obj.to_str().unwrap(), npy.to_str().unwrap());
    args.push("--json");
    let o = run(&args, None, 30);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["inside_voxels"].as_u64().unwrap() > 0, "{v}");
    let warnings = v["warnings"].to_string();
    assert!(warnings.contains("wound inward"), "{warnings}");
}

// 11. Terminal escapes.
#[test]
fn r17_11_info_escapes_control_characters() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("esc.prim");
    let mut model = Model::new(vec![sphere(0.5)]);
    model.set_metadata("note", "a\u{1b}[2J\rb\u{0}c").unwrap();
    write_prim(&f, &model);
    let o = run(&["info", f.to_str().unwrap()], None, 10);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(!text.contains('\u{1b}') && !text.contains('\r') && !text.contains('\u{0}'));
    assert!(text.contains("note = a\\u{1b}[2J\\rb\\u{0}c"), "{text}");
}

// 12. Strict parsing.
#[test]
fn r17_12_lenient_gltf_is_refused() {
    for (name, needles) in [
        ("gltf-base64-inner-padding.gltf", &["buffers[0].uri", "base64"][..]),
        (
            "gltf-sparse-duplicate-index.gltf",
            &["accessors[0]", "strictly increase"][..],
        ),
        ("glb-uriless-second-buffer.glb", &["buffers[1]", "BIN chunk"][..]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.npy");
        let g = regression(name);
        let o = run(&tsdf_args(g.to_str().unwrap(), out.to_str().unwrap()), None, 20);
        assert_error(&o, needles);
        assert!(!out.exists());
    }
}

// 1, on every command that reads a mesh: `--resource-root` and
// `--allow-outside-resources` are one flattened set of flags.

/// The corpus' control box as a `.gltf` in `dir/model/` whose one buffer is
/// `../cube.bin` (outside the model's folder); returns the `.gltf`'s path.
fn cube_gltf_with_buffer_outside(dir: &Path) -> PathBuf {
    let obj = common::corpus().join("broken/control_valid_box.obj");
    let mesh = prim::io::read_mesh(&obj, &prim::io::MeshReadOptions::DEFAULT)
        .unwrap()
        .mesh;
    let mut bin: Vec<u8> = mesh
        .positions()
        .iter()
        .flatten()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    let positions = bin.len();
    bin.extend(mesh.triangles().iter().flatten().flat_map(|i| i.to_le_bytes()));
    std::fs::write(dir.join("cube.bin"), &bin).unwrap();
    let (lo, hi) = (0..3)
        .map(|k| {
            let c = mesh.positions().iter().map(|p| p[k]);
            (c.clone().fold(f32::MAX, f32::min), c.fold(f32::MIN, f32::max))
        })
        .unzip::<f32, f32, Vec<f32>, Vec<f32>>();
    let gltf = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "../cube.bin", "byteLength": bin.len()}],
        "bufferViews": [
            {"buffer": 0, "byteLength": positions},
            {"buffer": 0, "byteOffset": positions, "byteLength": bin.len() - positions}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": mesh.positions().len(), "type": "VEC3", "min": lo, "max": hi},
            {"bufferView": 1, "componentType": 5125, "count": 3 * mesh.triangle_count(), "type": "SCALAR"}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
        "scene": 0
    });
    let model = dir.join("model");
    std::fs::create_dir_all(&model).unwrap();
    let path = model.join("cube.gltf");
    std::fs::write(&path, gltf.to_string()).unwrap();
    path
}

#[test]
fn r17_1_every_mesh_command_confines_gltf_resources() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let g = cube_gltf_with_buffer_outside(d);
    let gltf = g.to_str().unwrap();
    let obj = common::corpus().join("broken/control_valid_box.obj");
    let obj = obj.to_str().unwrap();
    let out = |name: &str| d.join("out").join(name).to_str().unwrap().to_string();
    std::fs::create_dir(d.join("out")).unwrap();
    let (prim_out, png, depth, mesh_out, tsdf_out) = (
        out("cube.prim"),
        out("cube.png"),
        out("depth"),
        out("cube.obj"),
        out("cube.npy"),
    );
    let commands: Vec<(&str, Vec<&str>)> = vec![
        (
            "import",
            vec!["import", gltf, "-o", &prim_out, "--resolution", "16", "--json"],
        ),
        ("convert", vec!["convert", gltf, &mesh_out]),
        (
            "eval candidate",
            vec!["eval", gltf, obj, "--points", "2000", "--iou-points", "2000", "--json"],
        ),
        (
            "eval reference",
            vec!["eval", obj, gltf, "--points", "2000", "--iou-points", "2000", "--json"],
        ),
        ("render", vec!["render", gltf, "-o", &png, "--size", "32", "--json"]),
        (
            "render --compare",
            vec!["render", obj, "--compare", gltf, "-o", &png, "--size", "32", "--json"],
        ),
        (
            "render-depth",
            vec![
                "render-depth",
                gltf,
                "-o",
                &depth,
                "--views",
                "2",
                "--size",
                "16",
                "--json",
            ],
        ),
        (
            "tsdf",
            vec!["tsdf", gltf, "-o", &tsdf_out, "--resolution", "8", "--json"],
        ),
    ];
    let root = d.to_str().unwrap();
    for (what, args) in &commands {
        // Refused by default, with the JSON path, and nothing written.
        let o = run(args, Some(1 << 20), 60);
        assert_error(&o, &["buffers[0].uri", "../cube.bin", "--allow-outside-resources"]);
        assert!(
            listing(&d.join("out")).is_empty(),
            "{what}: {:?}",
            listing(&d.join("out"))
        );
        // Accepted with the parent as the resource root, and with the flag.
        for extra in [vec!["--resource-root", root], vec!["--allow-outside-resources"]] {
            let mut args = args.clone();
            args.extend(extra.iter().copied());
            let o = run(&args, None, 120);
            assert_eq!(o.status.code(), Some(0), "{what} {extra:?}: {}", stderr(&o));
            std::fs::remove_dir_all(d.join("out")).unwrap();
            std::fs::create_dir(d.join("out")).unwrap();
        }
    }
    // A resource root that is not an ancestor of the buffer still refuses it.
    let o = run(
        &[
            "render",
            gltf,
            "-o",
            &png,
            "--resource-root",
            g.parent().unwrap().to_str().unwrap(),
        ],
        None,
        20,
    );
    assert_error(&o, &["buffers[0].uri", "leaves the resource root"]);
}

#[test]
fn r17_1_batch_import_confines_gltf_resources() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let g = cube_gltf_with_buffer_outside(d);
    let folder = g.parent().unwrap().to_str().unwrap().to_string();
    let out = d.join("out");
    let out_s = out.to_str().unwrap();
    let base = ["import", &folder, "-o", out_s, "--resolution", "16", "--json"];
    // A batch reports a file it could not import as a failed row, exit 1.
    let o = run(&base, Some(1 << 20), 60);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("buffers[0].uri"), "{text}");
    let root = d.to_str().unwrap();
    for extra in [vec!["--resource-root", root], vec!["--allow-outside-resources"]] {
        let mut args = base.to_vec();
        args.extend(extra.iter().copied());
        let o = run(&args, None, 120);
        assert_eq!(o.status.code(), Some(0), "{extra:?}: {}", stderr(&o));
        assert!(out.join("cube.prim").is_file(), "{:?}", listing(&out));
        std::fs::remove_dir_all(&out).unwrap();
    }
}

// 1, for multi-view input: a transforms.json's depth maps stay inside its
// folder (or `--resource-root`) as a glTF file's buffers do.
#[test]
fn r17_1_transforms_json_depth_maps_stay_inside_the_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let views = d.join("views");
    let obj = common::corpus().join("broken/control_valid_box.obj");
    let o = run(
        &[
            "render-depth",
            obj.to_str().unwrap(),
            "-o",
            views.to_str().unwrap(),
            "--views",
            "2",
            "--size",
            "16",
        ],
        None,
        30,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::rename(views.join("depth"), d.join("depth")).unwrap();
    let json = views.join("transforms.json");
    let text = std::fs::read_to_string(&json).unwrap();
    std::fs::write(&json, text.replace("\"depth/", "\"../depth/")).unwrap();
    let json = json.to_str().unwrap();
    let out = d.join("out");
    std::fs::create_dir(&out).unwrap();
    let (grid, model) = (out.join("g.npy"), out.join("m.prim"));
    let commands = [
        vec!["fuse", json, "-o", grid.to_str().unwrap(), "--resolution", "16"],
        vec!["import", json, "-o", model.to_str().unwrap(), "--resolution", "16"],
    ];
    let root = d.to_str().unwrap();
    for args in &commands {
        let o = run(args, Some(1 << 20), 30);
        assert_error(
            &o,
            &[
                "frames[0].depth_file_path",
                "../depth/0000.png",
                "leaves the resource root",
            ],
        );
        assert!(listing(&out).is_empty(), "{args:?}");
        for extra in [vec!["--resource-root", root], vec!["--allow-outside-resources"]] {
            let mut args = args.clone();
            args.extend(extra.iter().copied());
            let o = run(&args, None, 120);
            assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
            std::fs::remove_dir_all(&out).unwrap();
            std::fs::create_dir(&out).unwrap();
        }
    }
    // An absolute path is refused too (the file exists, only the rule refuses it).
    let absolute = d.join("depth/0000.png");
    let text = std::fs::read_to_string(json).unwrap();
    std::fs::write(json, text.replace("../depth/0000.png", absolute.to_str().unwrap())).unwrap();
    let o = run(&commands[0], None, 30);
    assert_error(&o, &["frames[0].depth_file_path", "an absolute path"]);
}

/// The contract of `corpus/regression/` for mesh files (fuzzer finds
/// included): read through the binary under a 1 GiB address space, each
/// gives a clean result (exit 0, or 2 with a message), never a panic, an
/// abort or a hang.
#[test]
fn regression_mesh_files_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let mut seen = 0;
    for entry in std::fs::read_dir(regression("")).unwrap() {
        let path = entry.unwrap().path();
        let is_mesh = prim::io::FileFormat::from_path(&path).is_some_and(prim::io::FileFormat::is_mesh);
        if !is_mesh {
            continue;
        }
        seen += 1;
        let out = dir.path().join("o.npy");
        let o = run(
            &tsdf_args(path.to_str().unwrap(), out.to_str().unwrap()),
            Some(1 << 20),
            30,
        );
        let e = stderr(&o);
        assert!(
            matches!(o.status.code(), Some(0 | 2)),
            "{}: {:?} {e}",
            path.display(),
            o.status
        );
        assert!(!e.contains("panicked"), "{}: {e}", path.display());
        if o.status.code() == Some(2) {
            assert!(e.starts_with("error: "), "{}: {e}", path.display());
        }
    }
    assert!(seen >= 12, "only {seen} mesh files in corpus/regression/");
}

// Fuzzer finds (tools/fuzz, docs/hostile-input.md): a POSITION that names no
// accessor panicked inside gltf-json's validation, in .gltf and in .glb.
#[test]
fn fuzz_gltf_position_index_out_of_range_is_an_error() {
    for name in [
        "gltf-position-index-out-of-range.gltf",
        "crash-060d13af3e9ac89b1386b1ca1a01bd09f93e8059.gltf",
        "crash-e9b5378e49eea0c1b58ef473ea2f775f21b63987.glb",
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("o.npy");
        let g = regression(name);
        let o = run(
            &tsdf_args(g.to_str().unwrap(), out.to_str().unwrap()),
            Some(1 << 20),
            20,
        );
        assert_error(
            &o,
            &[
                "meshes[0].primitives[0].attributes.POSITION",
                "accessor 0 does not exist",
            ],
        );
        assert!(!out.exists(), "{name}");
    }
}

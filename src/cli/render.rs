//! `prim render IN -o OUT.png`: a picture of a `.prim` file (coloured by
//! primitive type) or of a mesh, headless, with the library's software
//! rasterizer (`prim::render`); `--compare MESH` puts MESH on the left.

use super::common::{self, OutputKind};
use anyhow::Context;
use prim::io::FileFormat;
use prim::render::{render, union_bounds, Image, RenderOptions, Scene, View, MESH_COLOUR};
use prim::tess::TessOptions;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `prim render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// What to draw: a .prim / .prim.json file (coloured by primitive type) or
    /// a mesh (.obj, .stl, .gltf, .glb); `-` reads stdin.
    input: PathBuf,
    /// The PNG to write; `-` writes it to stdout.
    #[arg(short, long)]
    output: PathBuf,
    /// Size of each picture in pixels: `N` (square) or `WxH`.
    #[arg(long, default_value = "512")]
    size: String,
    /// Camera: iso, front, back, left, right, top, bottom, or AZ,EL in
    /// degrees (Y up; azimuth from +Z towards +X).
    #[arg(long, default_value = "iso", allow_hyphen_values = true)]
    view: String,
    /// Draw this file (typically the original mesh) on the left, with the same
    /// camera, and IN on the right.
    #[arg(long, value_name = "MESH")]
    compare: Option<PathBuf>,
    /// Tessellation of primitives: segments around each profile.
    #[arg(long, value_name = "N")]
    segments: Option<u32>,
    /// Print what was written as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    resources: super::args::ResourceArgs,
}

/// `N` or `WxH`.
fn parse_size(text: &str) -> anyhow::Result<(u32, u32)> {
    let bad = || anyhow::anyhow!("--size {text}: expected N or WxH in pixels, e.g. 512 or 800x600");
    let (w, h) = match text.split_once(['x', 'X']) {
        Some((w, h)) => (
            w.trim().parse().map_err(|_| bad())?,
            h.trim().parse().map_err(|_| bad())?,
        ),
        None => {
            let n = text.trim().parse().map_err(|_| bad())?;
            (n, n)
        }
    };
    Ok((w, h))
}

/// What an input file holds.
enum Input {
    Model(prim::model::Model),
    Mesh(prim::model::TriMesh),
}

/// Reads a `.prim` / `.prim.json` file (by extension, or for stdin by
/// content) or a mesh.
fn read_input(path: &Path, resources: &super::args::ResourceArgs) -> anyhow::Result<Input> {
    if common::is_dash(path) {
        let bytes = common::read_stdin()?;
        if let Some(model) = stdin_model(&bytes) {
            return Ok(Input::Model(model));
        }
        let format = prim::io::guess_format(&bytes)
            .ok_or_else(|| anyhow::anyhow!("reading stdin: neither a .prim file nor a mesh prim reads"))?;
        let read =
            prim::io::read_mesh_bytes(&bytes, format, None, &resources.read_options()).context("reading stdin")?;
        return Ok(Input::Mesh(read.mesh));
    }
    if FileFormat::from_path(path).is_some_and(FileFormat::is_prim) {
        Ok(Input::Model(common::read_model(path)?))
    } else {
        Ok(Input::Mesh(
            common::context(resources.read_mesh(path), "reading", path)?.mesh,
        ))
    }
}

/// The scene of an input; true when it holds primitives.
fn load(path: &Path, tess: &TessOptions, resources: &super::args::ResourceArgs) -> anyhow::Result<(Scene, bool)> {
    Ok(match read_input(path, resources)? {
        Input::Model(m) => (
            common::context(Scene::from_model(&m, tess), "tessellating", path)?,
            true,
        ),
        Input::Mesh(mesh) => (Scene::from_mesh(&mesh, MESH_COLOUR), false),
    })
}

/// stdin as a model when it is one: binary `.prim` by its magic, or JSON
/// that parses as `.prim.json` (other JSON is left to the glTF reader).
fn stdin_model(bytes: &[u8]) -> Option<prim::model::Model> {
    let options = prim::format::ReadOptions::DEFAULT;
    if bytes.starts_with(&prim::format::MAGIC) {
        return prim::format::from_bytes(bytes, &options).ok();
    }
    prim::format::json::from_slice(bytes, &options).ok()
}

/// Runs `prim render`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Everything that can be refused is refused before the input is read.
    common::check_output("-o", &args.output, OutputKind::Png, true)?;
    let (w, h) = parse_size(&args.size)?;
    let view = View::parse(&args.view)?;
    let options = RenderOptions::DEFAULT.with_size(w, h).with_view(view);
    options.validate()?;
    if common::is_dash(&args.input) && args.compare.as_deref().is_some_and(common::is_dash) {
        anyhow::bail!("only one of IN and --compare can be stdin");
    }
    let mut tess = TessOptions::DEFAULT;
    if let Some(n) = args.segments {
        tess = tess.with_segments(n);
    }
    tess.validate()?;

    let (scene, is_prim) = load(&args.input, &tess, &args.resources)?;
    let (image, triangles) = match &args.compare {
        None => (render(&scene, None, &options)?, scene.triangles.len()),
        Some(other) => {
            let (left, _) = load(other, &tess, &args.resources)?;
            let frame = union_bounds(left.bounds(), scene.bounds());
            let pictures = [render(&left, frame, &options)?, render(&scene, frame, &options)?];
            let gap = (w / 32).max(2);
            (
                Image::side_by_side(&pictures, gap),
                left.triangles.len() + scene.triangles.len(),
            )
        }
    };
    if common::is_dash(&args.output) {
        common::write_stdout(&image.to_png()?)?;
    } else {
        common::context(image.save_png(&args.output), "writing", &args.output)?;
    }
    let bytes = common::file_size(&args.output);
    if args.json {
        let report = serde_json::json!({
            "input": common::shown(&args.input),
            "compare": args.compare.as_deref().map(common::shown),
            "output": common::shown(&args.output),
            "width": image.width,
            "height": image.height,
            "triangles": triangles,
            "primitives": is_prim,
            "bytes": bytes,
        });
        // With the PNG on stdout the report goes to stderr.
        if common::is_dash(&args.output) {
            eprintln!("{report}");
        } else {
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
    } else if !common::is_dash(&args.output) {
        crate::say!(
            "{}: {}×{} pixels, {} triangles, {} bytes",
            args.output.display(),
            image.width,
            image.height,
            triangles,
            bytes
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    #[test]
    fn sizes_parse() {
        assert_eq!(super::parse_size("64").unwrap(), (64, 64));
        assert_eq!(super::parse_size("80x60").unwrap(), (80, 60));
        assert!(super::parse_size("80x").is_err());
        assert!(super::parse_size("-3").is_err());
    }
}

//! Every WGSL file parses and validates with naga, with the shared prelude in front, as the
//! renderer compiles it.

use render::frame::PRELUDE_WGSL;

#[test]
fn every_shader_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/shaders");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).expect("shader folder") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|e| e != "wgsl") || path.file_stem().is_some_and(|s| s == "prelude") {
            continue;
        }
        let source = format!("{PRELUDE_WGSL}\n{}", std::fs::read_to_string(&path).expect("readable"));
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        count += 1;
    }
    assert!(count >= 6, "lines, points, mesh, shells, voxels, text: found {count}");
}

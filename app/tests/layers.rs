//! app's layers hold: every import between app's modules points down the table in
//! ARCHITECTURE.md ("app's layers"), never up and never sideways to another module of the same
//! layer. The table is read from the document, so the document and the code cannot drift apart.
//!
//! An import is any path through `crate::X` or a `super::` chain that climbs to the crate root
//! and names `X`, anywhere in a file (doc comments included: a doc that points up is as wrong as
//! code that does).

#![allow(clippy::unwrap_used)] // Tests: a panic is the failure report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The layer of each module, from ARCHITECTURE.md's table.
fn layers(architecture: &str) -> BTreeMap<String, u32> {
    let section = architecture.split("## app's layers").nth(1).expect("ARCHITECTURE.md has \"## app's layers\"");
    let section = section.split("\n## ").next().unwrap();
    let mut out = BTreeMap::new();
    for line in section.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() > 3 {
            if let Ok(layer) = cells[1].parse::<u32>() {
                out.insert(cells[2].to_owned(), layer);
            }
        }
    }
    assert!(out.len() >= 5, "the layer table: {out:?}");
    out
}

/// Every `.rs` file under `dir`, as (path relative to `dir`, text).
fn sources(dir: &Path) -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let text = std::fs::read_to_string(&path).unwrap();
                out.push((path.strip_prefix(dir).unwrap().to_owned(), text));
            }
        }
    }
    out
}

/// The module path of a file: `console/ui/mod.rs` is `console::ui`, `console/ui/panels.rs` is
/// `console::ui::panels`, `view.rs` is `view`.
fn module_path(file: &Path) -> Vec<String> {
    let mut parts: Vec<String> = file.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" {
        parts.push(stem.to_owned());
    }
    parts
}

/// The top-level modules a file names through `crate::` or a `super::` chain to the root.
fn named_modules(file: &Path, text: &str) -> Vec<(String, usize)> {
    let here = module_path(file);
    let mut out = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            let before = &rest[..i];
            let after = &rest[i + "crate::".len()..];
            // `app::crate::` never happens; `$crate::` in macros is not app's.
            if !before.ends_with('$') {
                let name: String = after.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !name.is_empty() {
                    out.push((name, number + 1));
                }
            }
            rest = after;
        }
        let mut rest = line;
        while let Some(i) = rest.find("super::") {
            // Only a chain's start counts.
            let chain_start = !rest[..i].ends_with("super::");
            let mut tail = &rest[i..];
            let mut ups = 0;
            while let Some(t) = tail.strip_prefix("super::") {
                ups += 1;
                tail = t;
            }
            if chain_start && ups == here.len() {
                let name: String = tail.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                if !name.is_empty() {
                    out.push((name, number + 1));
                }
            }
            rest = &rest[i + "super::".len()..];
        }
    }
    out
}

/// Every import that points up or sideways, as `file:line: module (layer) -> module (layer)`.
fn violations(layers: &BTreeMap<String, u32>, files: &[(PathBuf, String)]) -> Vec<String> {
    let mut out = Vec::new();
    for (file, text) in files {
        let here = module_path(file);
        let Some(own) = here.first() else { continue };
        if own == "lib" || own == "main" {
            continue;
        }
        let Some(&own_layer) = layers.get(own) else {
            out.push(format!("{}: module `{own}` is not in ARCHITECTURE.md's layer table", file.display()));
            continue;
        };
        for (named, line) in named_modules(file, text) {
            if &named == own {
                continue;
            }
            match layers.get(&named) {
                Some(&layer) if layer < own_layer => {}
                Some(&layer) => out.push(format!(
                    "{}:{line}: {own} (layer {own_layer}) imports {named} (layer {layer})",
                    file.display()
                )),
                None => out.push(format!("{}:{line}: {own} names `{named}`, which has no layer", file.display())),
            }
        }
    }
    out
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_owned()
}

#[test]
fn app_imports_only_point_down() {
    let architecture = std::fs::read_to_string(root().join("../ARCHITECTURE.md")).unwrap();
    let layers = layers(&architecture);
    let files = sources(&root().join("src"));
    assert!(files.len() > 40, "{} files", files.len());
    let found = violations(&layers, &files);
    assert!(found.is_empty(), "imports that point up or sideways:\n{}", found.join("\n"));
}

#[test]
fn an_up_import_and_a_sideways_one_are_caught() {
    let layers: BTreeMap<String, u32> =
        [("flight", 0), ("view", 1), ("log", 2), ("headless", 3), ("console", 3), ("cli", 4)]
            .into_iter()
            .map(|(m, l)| (m.to_owned(), l))
            .collect();
    let file = |path: &str, text: &str| (PathBuf::from(path), text.to_owned());
    let clean = [
        file("flight/cycle.rs", "use super::held::HeldScan;\nuse crate::flight::map;\n"),
        file("log/reader.rs", "use crate::flight::record::CycleRecord;\nuse crate::view;\n"),
        file("cli/mod.rs", "use crate::console::run;\n"),
    ];
    assert!(violations(&layers, &clean).is_empty(), "{:?}", violations(&layers, &clean));
    let up = [file("flight/record.rs", "use link::LinkStatus;\nuse crate::console::protocol::Telemetry;\n")];
    let found = violations(&layers, &up);
    assert_eq!(found, vec!["flight/record.rs:2: flight (layer 0) imports console (layer 3)".to_owned()]);
    let sideways = [file("console/control.rs", "fn f() { crate::headless::fly(); }\n")];
    assert_eq!(violations(&layers, &sideways).len(), 1, "a module of the same layer");
    let climbing = [file("flight/cycle.rs", "use super::super::log::writer;\n")];
    assert_eq!(violations(&layers, &climbing).len(), 1, "a super chain to the root");
    let unknown = [file("extra.rs", "")];
    assert_eq!(violations(&layers, &unknown).len(), 1, "every module has a layer");
}

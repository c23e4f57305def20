//! The README agrees with what `report` wrote, and stays short.

use std::path::Path;

fn read(rel: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)).unwrap()
}

/// The lines of `text` between `open` and `close`.
fn block<'a>(text: &'a str, open: &str, close: &str) -> &'a str {
    let start = text.find(open).unwrap_or_else(|| panic!("no {open}")) + open.len();
    let end = start
        + text[start..]
            .find(close)
            .unwrap_or_else(|| panic!("no {close}"));
    text[start..end].trim_matches('\n')
}

#[test]
fn the_readme_headline_is_the_report_s_table_of_shipped_detectors() {
    let readme = read("README.md");
    let ours = block(&readme, "<!-- headline -->", "<!-- /headline -->");
    let report = read("reports/README.md");
    let section = block(&report, "## The shipped detectors\n", "\n## ");
    let table: Vec<&str> = section.lines().filter(|l| l.starts_with('|')).collect();
    assert!(
        table.len() > 2,
        "reports/README.md has no table of shipped detectors"
    );
    assert_eq!(
        ours,
        table.join("\n"),
        "README.md's headline table differs from reports/README.md's: paste the report's"
    );
}

#[test]
fn the_readme_is_short_and_links_only_to_files_that_exist() {
    let readme = read("README.md");
    let lines = readme.lines().count();
    assert!(
        lines <= 200,
        "README.md has {lines} lines; the reference goes to docs/"
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut rest = readme.as_str();
    let mut links = 0;
    while let Some(i) = rest.find("](") {
        let after = &rest[i + 2..];
        let end = after.find(')').expect("a closed link");
        let target = after[..end].split('#').next().unwrap();
        if !target.starts_with("http") {
            assert!(
                root.join(target).exists(),
                "README.md links to missing {target}"
            );
            links += 1;
        }
        rest = &after[end..];
    }
    assert!(
        links >= 8,
        "README.md links to {links} files, expected the docs and the figure"
    );
}

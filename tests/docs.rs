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

/// The `uio-fdi` command lines of the shell blocks of `text`, continuation
/// lines joined.
fn commands(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut current = String::new();
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with("```") {
            in_sh = t == "```sh";
            continue;
        }
        if !in_sh {
            continue;
        }
        if !current.is_empty() || t.starts_with("uio-fdi ") {
            current.push_str(t.trim_end_matches('\\'));
            current.push(' ');
            if !t.ends_with('\\') {
                out.push(std::mem::take(&mut current));
            }
        }
    }
    out
}

#[test]
fn every_flag_the_docs_show_is_a_flag_of_its_command() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut docs = vec![root.join("README.md")];
    for e in std::fs::read_dir(root.join("docs")).unwrap() {
        docs.push(e.unwrap().path());
    }
    let mut helps = std::collections::BTreeMap::new();
    let mut checked = 0;
    for doc in docs {
        let text = std::fs::read_to_string(&doc).unwrap();
        for cmd in commands(&text) {
            let cmd = cmd.split('#').next().unwrap();
            let mut words = cmd.split_whitespace().skip(1);
            let Some(sub) = words.next() else { continue };
            if sub.starts_with('<') {
                continue; // `uio-fdi <command> --help`
            }
            let help = helps.entry(sub.to_string()).or_insert_with(|| {
                let out = std::process::Command::new(env!("CARGO_BIN_EXE_uio-fdi"))
                    .args([sub, "--help"])
                    .output()
                    .unwrap();
                assert!(
                    out.status.success(),
                    "{}: `uio-fdi {sub}` is no command",
                    doc.display()
                );
                String::from_utf8_lossy(&out.stdout).into_owned()
            });
            for w in words {
                let w = w.trim_start_matches(['[', '(']);
                if let Some(flag) = w.strip_prefix("--") {
                    let flag: String = flag
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                        .collect();
                    assert!(
                        help.contains(&format!("--{flag}")),
                        "{} shows `uio-fdi {sub} --{flag}`, which {sub} does not take",
                        doc.display()
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} flags found in the docs' commands"
    );
}

/// Copy `from` into `to`, recursively.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dest = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &dest);
        } else {
            std::fs::copy(e.path(), &dest).unwrap();
        }
    }
}

/// docs/examples.md and docs/robot.md run as written: every command in a
/// sandbox holding a copy of `designs/`, with the output shown.
#[test]
fn the_examples_in_the_docs_run_with_the_output_shown() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let cases = trycmd::TestCases::new();
    cases.register_bin("uio-fdi", Path::new(env!("CARGO_BIN_EXE_uio-fdi")));
    for page in ["examples", "robot"] {
        let case = dir.path().join(format!("{page}.md"));
        std::fs::copy(root.join(format!("docs/{page}.md")), &case).unwrap();
        copy_tree(
            &root.join("designs"),
            &dir.path().join(format!("{page}.in/designs")),
        );
        if page == "robot" {
            let bags = root.join("tests/fixtures/bags");
            copy_tree(&bags, &dir.path().join("robot.in/bags"));
        }
        // An (empty) expected folder makes trycmd run the commands in a sandbox.
        std::fs::create_dir(dir.path().join(format!("{page}.out"))).unwrap();
        cases.case(&case);
    }
    cases.run();
}

/// The README's three commands are among the examples that run.
#[test]
fn the_readme_s_commands_are_run_by_the_examples() {
    let readme = read("README.md");
    let examples = read("docs/examples.md");
    let ran: Vec<String> = examples
        .lines()
        .filter_map(|l| l.strip_prefix("$ "))
        .map(|c| c.split_whitespace().collect::<Vec<_>>().join(" "))
        .collect();
    let shown: Vec<String> = commands(&readme)
        .into_iter()
        .map(|c| {
            c.split('#')
                .next()
                .unwrap()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ")
        })
        .filter(|c| {
            ["simulate", "calibrate", "detect"]
                .iter()
                .any(|s| c.starts_with(&format!("uio-fdi {s} ")))
        })
        .collect();
    assert!(shown.len() >= 3, "{shown:?}");
    for c in &shown {
        assert!(
            ran.contains(c),
            "README's `{c}` is not run by docs/examples.md"
        );
    }
}

/// The commands docs/evaluation.md gives for the shipped detectors set the
/// tests and isolation those files hold (the thresholds take minutes to
/// fit; `report` rebuilds them from the files' own settings).
#[test]
fn the_documented_commands_give_the_shipped_detectors_settings() {
    #[derive(serde::Deserialize)]
    struct Settings {
        test: uio_fdi::detection::TestSettings,
        isolation: uio_fdi::detection::IsolationSettings,
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut checked = 0;
    for cmd in commands(&read("docs/evaluation.md")) {
        let words: Vec<&str> = cmd.split_whitespace().collect();
        let Some(out) = words.windows(2).find(|w| w[0] == "-o").map(|w| w[1]) else {
            continue;
        };
        if words.get(1) != Some(&"calibrate") || !out.starts_with("designs/detectors/") {
            continue;
        }
        let printed = std::process::Command::new(env!("CARGO_BIN_EXE_uio-fdi"))
            .current_dir(root)
            .args(&words[1..])
            .arg("--print-settings")
            .output()
            .unwrap();
        assert!(
            printed.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&printed.stderr)
        );
        let s: Settings = serde_yaml::from_slice(&printed.stdout).unwrap();
        let shipped = uio_fdi::detection::DetectorFile::load(&root.join(out)).unwrap();
        assert_eq!(s.test, shipped.test, "{out}: the documented command's test");
        assert_eq!(
            s.isolation, shipped.isolation,
            "{out}: the documented command's isolation"
        );
        checked += 1;
    }
    assert_eq!(checked, 3, "the three documented rebuilds");
}

//! The docs' facts about verify's checks, held against the code: the number and the names of the
//! checks that `checks::run_all` runs (`checks::CHECK_IDS`) are the ones README.md,
//! ARCHITECTURE.md, docs/verify.md and the crate docs state. A check added or renamed without the
//! docs fails here.

use verify::checks::CHECK_IDS;
use verify::report::short::short_title;

/// A file of the repository, by its path from the root.
fn read(path: &str) -> String {
    let full = format!("{}/../{path}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("{full}: {e}"))
}

const NUMBER_WORDS: [&str; 13] = [
    "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    "eleven", "twelve",
];

/// Every count of checks `text` states in words ("runs seven checks", "five numerical checks").
fn stated_counts(text: &str) -> Vec<usize> {
    let words: Vec<String> = text
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .collect();
    let word = |i: usize| words.get(i).map_or("", String::as_str);
    (0..words.len())
        .filter_map(|i| {
            let n = NUMBER_WORDS.iter().position(|x| *x == word(i))?;
            let counts =
                word(i + 1) == "checks" || (word(i + 1) == "numerical" && word(i + 2) == "checks");
            counts.then_some(n)
        })
        .collect()
}

/// The count in words is the number of checks wherever `path` states one, and it states one.
fn assert_count(path: &str, text: &str) {
    let counts = stated_counts(text);
    assert!(!counts.is_empty(), "{path} states no number of checks");
    for n in counts {
        assert_eq!(n, CHECK_IDS.len(), "{path} says {} checks", NUMBER_WORDS[n]);
    }
}

/// The ids in backticks in `text`, in order.
fn backticked(text: &str) -> Vec<&str> {
    text.split('`').skip(1).step_by(2).collect()
}

#[test]
fn the_count_of_checks_in_words_is_found_and_checked() {
    // The test's own reader, on sentences like the docs': it must be able to fail.
    assert_eq!(stated_counts("It runs five checks."), [5]);
    assert_eq!(stated_counts("seven numerical checks; the checks"), [7]);
    assert!(stated_counts("check 7 of the checks").is_empty());
}

/// README.md: "runs seven checks", and the sample report of mass_spring lists each check by
/// number and short title, in order.
#[test]
fn readme_names_every_check() {
    let text = read("README.md");
    assert_count("README.md", &text);
    let start = text
        .find("<!-- verify-mass-spring")
        .expect("README.md: the mass_spring report");
    let block = &text[start..];
    let block = &block[..block.find("\n```\n").expect("end of the report")];
    let listed: Vec<(usize, String)> = block
        .lines()
        .filter_map(|l| {
            let (number, rest) = l.trim_start().split_once(". ")?;
            let number = number.parse().ok()?;
            // The short title, up to the verdict column (two spaces or more).
            let title = rest.split("  ").next()?.trim().to_string();
            Some((number, title))
        })
        .collect();
    let expected: Vec<(usize, String)> = CHECK_IDS
        .iter()
        .enumerate()
        .map(|(i, id)| (i + 1, short_title(id).to_string()))
        .collect();
    assert_eq!(listed, expected, "README.md's mass_spring report");
}

/// ARCHITECTURE.md: the crate table's row for verify counts the checks and names their ids.
#[test]
fn architecture_names_every_check() {
    let text = read("ARCHITECTURE.md");
    assert_count("ARCHITECTURE.md", &text);
    let row = text
        .lines()
        .find(|l| l.starts_with("| `verify` |"))
        .expect("ARCHITECTURE.md: the row of verify");
    let at =
        row.find("numerical checks (").expect("the checks, named") + "numerical checks (".len();
    let names = &row[at..at + row[at..].find(')').expect("end of the list")];
    assert_eq!(backticked(names), CHECK_IDS, "ARCHITECTURE.md: {names}");
}

/// docs/verify.md: one heading "### Check N: `id` — …" per check, in order.
#[test]
fn docs_verify_has_a_section_per_check() {
    let text = read("docs/verify.md");
    assert_count("docs/verify.md", &text);
    let headings: Vec<(usize, &str)> = text
        .lines()
        .filter_map(|l| {
            let rest = l.strip_prefix("### Check ")?;
            let (number, rest) = rest.split_once(": ")?;
            Some((number.parse().ok()?, *backticked(rest).first()?))
        })
        .collect();
    let expected: Vec<(usize, &str)> = CHECK_IDS
        .iter()
        .enumerate()
        .map(|(i, id)| (i + 1, *id))
        .collect();
    assert_eq!(headings, expected, "docs/verify.md's check headings");
}

/// The crate docs (verify/src/lib.rs) and verify/ARCHITECTURE.md count them too.
#[test]
fn crate_docs_count_the_checks() {
    for path in ["verify/src/lib.rs", "verify/ARCHITECTURE.md"] {
        assert_count(path, &read(path));
    }
}

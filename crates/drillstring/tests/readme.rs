//! The README's case-file reference is the embedded default case, so it cannot drift.

#[test]
fn readme_reference_is_the_default_case() {
    let readme = include_str!("../../../README.md");
    let start = readme
        .find("<!-- BEGIN DEFAULT CASE -->\n```toml\n")
        .expect("README begin marker");
    let body = &readme[start + "<!-- BEGIN DEFAULT CASE -->\n```toml\n".len()..];
    let end = body
        .find("```\n<!-- END DEFAULT CASE -->")
        .expect("README end marker");
    assert_eq!(
        body[..end].trim_end(),
        drillstring::config::DEFAULT_CASE_TOML.trim_end(),
        "README.md's case reference is stale: run scripts/sync-readme"
    );
}

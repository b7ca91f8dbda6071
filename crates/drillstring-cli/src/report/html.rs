//! HTML building blocks of the report: escaping, the page frame with its stylesheet and table of
//! contents, tables and figures. Plain strings, no template engine: the page is small and its
//! structure is fixed, and every piece of user text goes through [`escape`].

use std::fmt::Write as _;

/// Escapes text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// The stylesheet: one readable column beside a sticky table of contents; the figures' own
/// style (fonts, palette) comes from [`crate::plot`], so the page only sizes them.
const CSS: &str = r#"
:root { --ink: #1d1d1f; --muted: #5b5b66; --rule: #d8d8de; --accent: #0072b2; --ok: #1b7f4b; --off: #b3261e; }
* { box-sizing: border-box; }
body { margin: 0; font: 16px/1.55 "DejaVu Sans", Helvetica, Arial, sans-serif; color: var(--ink); background: #fafafa; }
.layout { display: grid; grid-template-columns: 15rem minmax(0, 1fr); max-width: 82rem; margin: 0 auto; }
nav { position: sticky; top: 0; align-self: start; height: 100vh; overflow-y: auto; padding: 1.5rem 1rem; border-right: 1px solid var(--rule); background: #f3f3f6; }
nav h2 { font-size: 0.8rem; text-transform: uppercase; letter-spacing: 0.06em; color: var(--muted); margin: 0 0 0.6rem; }
nav ol { margin: 0; padding-left: 1.2rem; }
nav li { margin: 0.3rem 0; }
nav a { color: var(--ink); text-decoration: none; }
nav a:hover { color: var(--accent); text-decoration: underline; }
main { padding: 1.5rem 2.5rem 4rem; min-width: 0; }
h1 { font-size: 1.9rem; margin: 0 0 0.4rem; }
h2 { font-size: 1.45rem; margin: 2.6rem 0 0.8rem; padding-top: 0.6rem; border-top: 2px solid var(--rule); }
h3 { font-size: 1.1rem; margin: 1.6rem 0 0.6rem; }
p.lead { color: var(--muted); margin-top: 0; }
.note { background: #fff8e1; border-left: 4px solid #e69f00; padding: 0.6rem 1rem; margin: 1rem 0; }
table { border-collapse: collapse; margin: 0.8rem 0 1.2rem; font-size: 0.92rem; background: #fff; }
th, td { border: 1px solid var(--rule); padding: 0.3rem 0.65rem; text-align: left; vertical-align: top; }
th { background: #eef0f4; font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.ok .diff { color: var(--ok); }
tr.off .diff { color: var(--off); font-weight: 600; }
figure { margin: 1.2rem 0 2rem; background: #fff; border: 1px solid var(--rule); padding: 0.8rem; }
figure svg { display: block; width: 100%; height: auto; max-width: 1000px; margin: 0 auto; }
figcaption { font-size: 0.92rem; margin-top: 0.6rem; color: var(--ink); }
figcaption .source { display: block; color: var(--muted); margin-top: 0.3rem; }
code { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: 0.86em; background: #eef0f4; padding: 0.05rem 0.3rem; border-radius: 3px; }
code.command span, .flag { white-space: nowrap; }
a { color: var(--accent); }
@media (max-width: 60rem) { .layout { display: block; } nav { position: static; height: auto; border-right: 0; } main { padding: 1rem; } }
@media print { nav { display: none; } .layout { display: block; } }
"#;

/// A whole page: title, table of contents (`(id, title)` per section) and body.
pub fn page(title: &str, toc: &[(&str, &str)], body: &str) -> String {
    let mut nav = String::new();
    for (id, name) in toc {
        let _ = write!(nav, "<li><a href=\"#{id}\">{}</a></li>", escape(name));
    }
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<div class=\"layout\">\n\
         <nav><h2>Contents</h2><ol>{nav}</ol></nav>\n<main>\n{body}\n</main>\n</div>\n</body>\n</html>\n",
        escape(title)
    )
}

/// A section with its heading.
pub fn section(id: &str, title: &str, content: &str) -> String {
    format!(
        "<section id=\"{id}\">\n<h2>{}</h2>\n{content}\n</section>\n",
        escape(title)
    )
}

/// A cell of a [`table`]: text, or a number aligned right.
pub enum Cell {
    /// Text, escaped.
    Text(String),
    /// A number (already formatted), right-aligned.
    Num(String),
    /// Trusted HTML (links, code), inserted as is.
    Html(String),
}

/// A table with a header row; `row_classes` (may be empty) sets a class per row.
pub fn table(headers: &[&str], rows: &[Vec<Cell>], row_classes: &[&str]) -> String {
    let mut out = String::from("<table>\n<thead><tr>");
    for h in headers {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for (i, row) in rows.iter().enumerate() {
        match row_classes.get(i).filter(|c| !c.is_empty()) {
            Some(class) => {
                let _ = write!(out, "<tr class=\"{class}\">");
            }
            None => out.push_str("<tr>"),
        }
        for cell in row {
            match cell {
                Cell::Text(t) => {
                    let _ = write!(out, "<td>{}</td>", escape(t));
                }
                Cell::Num(t) => {
                    let _ = write!(out, "<td class=\"num\">{}</td>", escape(t));
                }
                Cell::Html(h) => {
                    let _ = write!(out, "<td>{h}</td>");
                }
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody>\n</table>\n");
    out
}

/// A command line as code that wraps only between its words: a browser would otherwise break
/// `--config` after a hyphen. Copying it gives the command as typed.
pub fn command(text: &str) -> String {
    let words: Vec<String> = text
        .split(' ')
        .map(|w| format!("<span>{}</span>", escape(w)))
        .collect();
    format!("<code class=\"command\">{}</code>", words.join(" "))
}

/// Text for HTML in which a flag (`--quick`) never breaks after its hyphens.
pub fn prose(text: &str) -> String {
    let words: Vec<String> = text
        .split(' ')
        .map(|w| {
            if w.contains("--") {
                format!("<span class=\"flag\">{}</span>", escape(w))
            } else {
                escape(w)
            }
        })
        .collect();
    words.join(" ")
}

/// A link to a file of the report.
pub fn file_link(path: &str) -> String {
    format!("<a href=\"{}\">{}</a>", escape(path), escape(path))
}

/// A figure: the inline SVG, its caption, links to its data and image files, and the command
/// that regenerates it.
pub fn figure(svg: &str, caption: &str, files: &[String], regenerate: &str) -> String {
    let links: Vec<String> = files.iter().map(|f| file_link(f)).collect();
    format!(
        "<figure>\n{svg}\n<figcaption>{}<span class=\"source\">Data: {} · \
         Regenerate: {}</span></figcaption>\n</figure>\n",
        escape(caption),
        links.join(", "),
        command(regenerate)
    )
}

/// An SVG document ready to inline: without an XML prolog or doctype, labelled for screen
/// readers.
pub fn inline_svg(document: &str, label: &str) -> String {
    let start = document.find("<svg").unwrap_or(0);
    let svg = &document[start..];
    svg.replacen(
        "<svg",
        &format!("<svg role=\"img\" aria-label=\"{}\"", escape(label)),
        1,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }

    #[test]
    fn commands_break_only_between_words() {
        assert_eq!(
            command("drillstring map --out a&b"),
            "<code class=\"command\"><span>drillstring</span> <span>map</span> \
             <span>--out</span> <span>a&amp;b</span></code>"
        );
        assert!(CSS.contains("code.command span, .flag { white-space: nowrap; }"));
    }

    #[test]
    fn inline_svg_drops_the_prolog() {
        let s = inline_svg("<?xml version=\"1.0\"?>\n<svg width=\"1\"></svg>", "x");
        assert!(s.starts_with("<svg role=\"img\" aria-label=\"x\" width"));
    }
}

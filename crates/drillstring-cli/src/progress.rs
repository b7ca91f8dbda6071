//! Progress bars for anything that takes more than a second: shown on a terminal only (never
//! when stdout or stderr is redirected, so logs and pipes stay clean).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// A bar over `total` units labelled `what`; hidden with `quiet` or unless both stdout and
/// stderr are terminals.
pub fn bar(total: u64, what: &str, unit: &str, quiet: bool) -> ProgressBar {
    if quiet || !std::io::stdout().is_terminal() || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    let template =
        format!("{what} [{{bar:40}}] {{pos}}/{{len}} {unit}  {{elapsed}} elapsed, ETA {{eta}}");
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

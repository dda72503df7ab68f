//! The page's HTML: escaping, the small markdown subset the commands write (headings,
//! tables, lists, paragraphs, `code`, **bold**, *italics*, `<u>`), figures as base64 data
//! URIs, and the page itself with three.js and the replay script inlined.

use std::fmt::Write as _;

/// three.js r170, unchanged (host-sim/assets/three/README.md says how it was fetched).
pub const THREE_JS: &str = include_str!("../../../assets/three/three.module.min.js");

/// The page's own script: the replay and the checks the browser test reads.
const PAGE_JS: &str = include_str!("page.js");

/// The page's style sheet.
const PAGE_CSS: &str = include_str!("page.css");

/// `s` with `&`, `<`, `>` and `"` escaped.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

/// Standard base64 with padding.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(char::from(ALPHABET[((n >> (18 - 6 * i)) & 63) as usize]));
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Replaces each pair of `marker`s in already escaped text by `<tag>`/`</tag>` (an odd
/// count is left alone: a lone `*` is not emphasis).
fn pairs(s: &str, marker: &str, tag: &str) -> String {
    let parts: Vec<&str> = s.split(marker).collect();
    if parts.len() < 3 || parts.len().is_multiple_of(2) {
        return s.to_string();
    }
    let mut out = String::new();
    for (i, p) in parts.iter().enumerate() {
        if i > 0 {
            out.push_str(&if i % 2 == 1 { format!("<{tag}>") } else { format!("</{tag}>") });
        }
        out.push_str(p);
    }
    out
}

/// One line of markdown text as HTML: `code` spans, then bold, italics and `<u>` outside
/// them; everything else escaped.
pub fn inline(s: &str) -> String {
    let mut out = String::new();
    for (i, part) in s.split('`').enumerate() {
        if i % 2 == 1 {
            let _ = write!(out, "<code>{}</code>", escape(part));
            continue;
        }
        let t = escape(part).replace("&lt;u&gt;", "<u>").replace("&lt;/u&gt;", "</u>");
        out.push_str(&pairs(&pairs(&t, "**", "strong"), "*", "em"));
    }
    out
}

fn cells(line: &str) -> Vec<&str> {
    let t = line.trim();
    let t = t.strip_prefix('|').unwrap_or(t);
    let t = t.strip_suffix('|').unwrap_or(t);
    t.split('|').map(str::trim).collect()
}

fn is_rule(line: &str) -> bool {
    cells(line).iter().all(|c| !c.is_empty() && c.chars().all(|ch| matches!(ch, '-' | ':')))
}

/// An HTML table: `header` cells, then `rows` (cells already HTML).
pub fn table(header: &[String], rows: &[Vec<String>]) -> String {
    let mut s = String::from("<div class=\"table\"><table>\n<thead><tr>");
    for h in header {
        let _ = write!(s, "<th>{h}</th>");
    }
    s.push_str("</tr></thead>\n<tbody>\n");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{c}</td>");
        }
        s.push_str("</tr>\n");
    }
    s.push_str("</tbody></table></div>\n");
    s
}

/// Markdown as the commands write it, as HTML; headings are `<h3>` or below (the page has
/// its own `<h1>` and `<h2>`).
pub fn markdown(md: &str) -> String {
    let lines: Vec<&str> = md.lines().collect();
    let mut out = String::new();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i].trim_end();
        if line.trim().is_empty() {
            i += 1;
        } else if line.starts_with('#') {
            let level = line.chars().take_while(|&c| c == '#').count();
            let h = level.clamp(3, 6);
            let _ = writeln!(out, "<h{h}>{}</h{h}>", inline(line[level..].trim()));
            i += 1;
        } else if line.starts_with('|') {
            let start = i;
            while i < lines.len() && lines[i].trim_start().starts_with('|') {
                i += 1;
            }
            out.push_str(&markdown_table(&lines[start..i]));
        } else if line.starts_with("- ") {
            out.push_str("<ul>\n");
            while i < lines.len() && lines[i].starts_with("- ") {
                let _ = writeln!(out, "<li>{}</li>", inline(&lines[i][2..]));
                i += 1;
            }
            out.push_str("</ul>\n");
        } else {
            let start = i;
            while i < lines.len() && !lines[i].trim().is_empty() && !starts_block(lines[i]) {
                i += 1;
            }
            let text: Vec<&str> = lines[start..i].iter().map(|l| l.trim()).collect();
            let _ = writeln!(out, "<p>{}</p>", inline(&text.join(" ")));
        }
    }
    out
}

fn starts_block(line: &str) -> bool {
    line.starts_with('#') || line.starts_with('|') || line.starts_with("- ")
}

fn markdown_table(lines: &[&str]) -> String {
    let header: Vec<String> = cells(lines[0]).into_iter().map(inline).collect();
    let body = if lines.len() > 1 && is_rule(lines[1]) { &lines[2..] } else { &lines[1..] };
    let rows: Vec<Vec<String>> = body.iter().map(|l| cells(l).into_iter().map(inline).collect()).collect();
    table(&header, &rows)
}

/// A PNG figure embedded as a data URI, with its caption.
pub fn figure(png: &[u8], alt: &str, caption: &str) -> String {
    format!(
        "<figure><img alt=\"{}\" src=\"data:image/png;base64,{}\"><figcaption>{}</figcaption></figure>\n",
        escape(alt),
        base64(png),
        inline(caption)
    )
}

/// A note that something is missing and which command makes it.
pub fn missing(what: &str, command: &str) -> String {
    format!(
        "<p class=\"missing\">Not on this page: {}. Made by <code>{}</code>.</p>\n",
        inline(what),
        escape(command)
    )
}

/// One section of the page.
pub struct Section {
    /// The anchor.
    pub id: &'static str,
    /// The heading.
    pub title: String,
    /// The body (HTML).
    pub body: String,
}

/// The replay's two canvases and controls.
fn replay_section(caption: &str) -> String {
    format!(
        "<div id=\"replay\">\n<div class=\"views\">\n\
         <div class=\"view\"><canvas id=\"view-0\" width=\"640\" height=\"420\"></canvas><div class=\"label\" id=\"label-0\"></div></div>\n\
         <div class=\"view\"><canvas id=\"view-1\" width=\"640\" height=\"420\"></canvas><div class=\"label\" id=\"label-1\"></div></div>\n\
         </div>\n<div class=\"controls\"><button id=\"play\" type=\"button\">Pause</button>\
         <input id=\"time\" type=\"range\" min=\"0\" max=\"1000\" value=\"0\" step=\"1\" aria-label=\"time\">\
         <span id=\"clock\"></span></div>\n<p class=\"caption\">{}</p>\n</div>\n",
        inline(caption)
    )
}

/// The whole page: `title`, the header lines, the replay (its JSON document and caption),
/// then `sections`.
pub fn page(
    title: &str,
    header: &str,
    replay_json: &str,
    replay_caption: &str,
    sections: &[Section],
) -> String {
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n\
         <style>\n{PAGE_CSS}</style>\n</head>\n<body data-ready=\"0\">\n<header>\n<h1>{}</h1>\n{header}</header>\n<nav>",
        escape(title),
        escape(title)
    );
    s.push_str("<a href=\"#replay-section\">Replay</a>");
    for sec in sections {
        let _ = write!(s, "<a href=\"#{}\">{}</a>", sec.id, escape(&sec.title));
    }
    s.push_str("</nav>\n<main>\n<section id=\"replay-section\">\n<h2>Replay: clean and under the strongest attack</h2>\n");
    s.push_str(&replay_section(replay_caption));
    s.push_str("</section>\n");
    for sec in sections {
        let _ = write!(
            s,
            "<section id=\"{}\">\n<h2>{}</h2>\n{}</section>\n",
            sec.id,
            escape(&sec.title),
            sec.body
        );
    }
    s.push_str("<div id=\"errors\" hidden></div>\n</main>\n");
    // JSON inside <script>: "</" would end the element; "<\/" is the same JSON string.
    let _ = writeln!(
        s,
        "<script type=\"application/json\" id=\"replay-data\">{}</script>",
        replay_json.replace("</", "<\\/")
    );
    let _ = writeln!(s, "<script type=\"text/plain\" id=\"three-src\">{THREE_JS}</script>");
    let _ = write!(s, "<script type=\"module\">\n{PAGE_JS}</script>\n</body>\n</html>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_the_standard_alphabet_and_padding() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        assert_eq!(base64(&[0xff, 0xfe, 0x00]), "//4A");
    }

    #[test]
    fn markdown_tables_lists_and_inline_marks() {
        let md = "### Title\n\nMade by `a <b>`.\n\n| A | B |\n|---|---|\n| **x** | <u>y</u> |\n\n- one *two*\n- 2 * 3\n";
        let html = markdown(md);
        assert!(html.contains("<h3>Title</h3>"), "{html}");
        assert!(html.contains("<code>a &lt;b&gt;</code>"), "{html}");
        assert!(html.contains("<th>A</th><th>B</th>"), "{html}");
        assert!(html.contains("<td><strong>x</strong></td><td><u>y</u></td>"), "{html}");
        assert!(html.contains("<li>one <em>two</em></li>") && html.contains("<li>2 * 3</li>"), "{html}");
    }

    #[test]
    fn three_js_holds_nothing_that_ends_its_script_element() {
        assert!(!THREE_JS.contains("</script"));
        assert!(THREE_JS.contains("WebGLRenderer"));
    }
}

//! The page's HTML: escaping, the commands' markdown (pulldown-cmark), figures as base64
//! data URIs, and the page itself with three.js and the replay script inlined.

use std::fmt::Write as _;

use pulldown_cmark::{Event, HeadingLevel, Options, Parser, Tag, TagEnd};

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
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// Markdown events as the page shows them: headings at `<h3>` or below (the page has its
/// own `<h1>` and `<h2>`), tables in a scrolling `<div class="table">`, and raw HTML escaped
/// as text (file and policy names reach the markdown), but for `<u>` and `</u>`.
fn page_events<'a>(md: &'a str) -> impl Iterator<Item = Event<'a>> {
    Parser::new_ext(md, Options::ENABLE_TABLES).flat_map(|event| match event {
        Event::Start(Tag::Heading { level, id, classes, attrs }) => {
            vec![Event::Start(Tag::Heading { level: level.max(HeadingLevel::H3), id, classes, attrs })]
        }
        Event::End(TagEnd::Heading(level)) => vec![Event::End(TagEnd::Heading(level.max(HeadingLevel::H3)))],
        Event::Start(Tag::Table(align)) => {
            vec![Event::Html("<div class=\"table\">".into()), Event::Start(Tag::Table(align))]
        }
        Event::End(TagEnd::Table) => vec![Event::End(TagEnd::Table), Event::Html("</div>\n".into())],
        Event::Html(h) | Event::InlineHtml(h) if matches!(h.as_ref(), "<u>" | "</u>") => {
            vec![Event::InlineHtml(h)]
        }
        Event::Html(h) | Event::InlineHtml(h) => vec![Event::Text(h)],
        other => vec![other],
    })
}

/// One line of markdown text (`code`, **bold**, *italics*, `<u>`) as HTML, with no
/// paragraph around it.
pub fn inline(s: &str) -> String {
    let events =
        page_events(s).filter(|e| !matches!(e, Event::Start(Tag::Paragraph) | Event::End(TagEnd::Paragraph)));
    let mut out = String::new();
    pulldown_cmark::html::push_html(&mut out, events);
    out.trim_end().to_string()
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

/// Markdown as the commands write it (headings, tables, lists, paragraphs, `code`,
/// **bold**, *italics*, `<u>`), as HTML ([`page_events`]).
pub fn markdown(md: &str) -> String {
    let mut out = String::new();
    pulldown_cmark::html::push_html(&mut out, page_events(md));
    out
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
    fn raw_html_in_the_markdown_is_shown_as_text_but_for_underlines() {
        let html = markdown("policy <script>alert(1)</script>.img\n\n<img src=x onerror=y>\n");
        assert!(!html.contains("<script") && !html.contains("<img"), "{html}");
        assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"), "{html}");
        assert_eq!(inline("a <u>b</u> `c`"), "a <u>b</u> <code>c</code>");
        assert!(markdown("# Top\n").contains("<h3>Top</h3>"));
        let escaped_pipe = markdown("| a | b |\n|---|---|\n| mu(.\\|s) | z |\n");
        assert!(escaped_pipe.contains("<td>mu(.|s)</td><td>z</td>"), "{escaped_pipe}");
    }

    #[test]
    fn three_js_holds_nothing_that_ends_its_script_element() {
        assert!(!THREE_JS.contains("</script"));
        assert!(THREE_JS.contains("WebGLRenderer"));
    }
}

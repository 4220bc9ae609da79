//! The report page: what an evaluation (or the demo) has to say, as
//! sections of text, tables with headers and captions, and figures with
//! captions, rendered as HTML from a template (`report.html.j2`, with
//! minijinja: every value escaped) or as markdown. Links to figures are
//! relative to the report's folder, so the folder can be moved whole.

use super::paper::FigureFile;
use crate::error::{Context, Result};
use std::path::{Component, Path, PathBuf};

static TEMPLATE: &str = include_str!("report.html.j2");

/// A whole report page: title, opening paragraphs, the models compared and the sections.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Page {
    /// The page's title, shown as its top heading.
    pub title: String,
    /// Paragraphs shown before the model list and the sections.
    pub intro: Vec<String>,
    /// The models compared.
    pub models: Vec<ModelLine>,
    /// The sections, in order.
    pub sections: Vec<Section>,
}

/// One model's line.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelLine {
    /// The name a reader knows it by.
    pub name: String,
    /// The model file's path as the report names it.
    pub file: String,
    /// Its architecture in words.
    pub description: String,
    /// Parameters in the file.
    pub params: usize,
}

/// A section: a heading, notes, paragraphs, tables, figures and an
/// optional preformatted block.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Section {
    /// The heading it is shown under.
    pub heading: String,
    /// Things the reader must not miss (e.g. why there are no figures).
    pub notes: Vec<String>,
    /// Paragraphs of plain text, shown in order before the tables.
    pub text: Vec<String>,
    /// Tables shown in the section, in order.
    pub tables: Vec<Table>,
    /// Figures shown in the section, in order.
    pub figures: Vec<Figure>,
    /// Preformatted text (e.g. the firmware-in-the-loop summaries).
    pub pre: Option<String>,
}

/// A table with its heading, caption and header row.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Table {
    /// The heading it is shown under.
    pub heading: String,
    /// What it shows, on which data.
    pub caption: String,
    /// The header row's cells, one per column.
    pub header: Vec<String>,
    /// Rows (each as long as the header).
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// The table in markdown (heading, caption, header, rows).
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "{}\n\n| {} |\n|{}\n",
            self.heading,
            self.header.join(" | "),
            "---|".repeat(self.header.len())
        );
        for r in &self.rows {
            s += &format!("| {} |\n", r.join(" | "));
        }
        s
    }
}

/// A figure as the page shows it: links relative to the page.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Figure {
    /// The PNG, relative to the page.
    pub src: String,
    /// The SVG, relative to the page.
    pub svg: String,
    /// The text shown under the figure.
    pub caption: String,
}

impl Figure {
    /// A figure file as linked from a page in `page_dir`.
    pub fn of(f: &FigureFile, page_dir: &Path) -> Figure {
        Figure {
            src: relative(page_dir, &f.png),
            svg: relative(page_dir, &f.svg),
            caption: f.caption.clone(),
        }
    }
}

impl Page {
    /// The page as HTML.
    pub fn html(&self) -> Result<String> {
        let mut env = minijinja::Environment::new();
        // Every value escaped for HTML text and attributes (&, <, >, quotes),
        // but not `/`, so that links read as written.
        env.set_formatter(|out, _state, value| {
            let s = value.to_string();
            let mut esc = String::with_capacity(s.len());
            for c in s.chars() {
                match c {
                    '&' => esc.push_str("&amp;"),
                    '<' => esc.push_str("&lt;"),
                    '>' => esc.push_str("&gt;"),
                    '"' => esc.push_str("&quot;"),
                    '\'' => esc.push_str("&#39;"),
                    c => esc.push(c),
                }
            }
            out.write_str(&esc).map_err(minijinja::Error::from)
        });
        env.add_template("report.html", TEMPLATE)
            .context("the report template does not parse")?;
        let t = env.get_template("report.html")?;
        t.render(self)
            .context("the report template does not render")
    }

    /// The page as markdown.
    pub fn markdown(&self) -> String {
        let mut s = format!("# {}\n\n", self.title);
        for p in &self.intro {
            s += &format!("{p}\n\n");
        }
        s += "## Models\n\n";
        for m in &self.models {
            s += &format!(
                "- **{}** (`{}`): {}, {} parameters\n",
                m.name, m.file, m.description, m.params
            );
        }
        for sec in &self.sections {
            s += &format!("\n## {}\n\n", sec.heading);
            for n in &sec.notes {
                s += &format!("> {n}\n\n");
            }
            for p in &sec.text {
                s += &format!("{p}\n\n");
            }
            for t in &sec.tables {
                s += &format!("### {}\n\n*{}*\n\n", t.heading, t.caption);
                s += &t
                    .markdown()
                    .split_once('\n')
                    .map_or(String::new(), |x| x.1.to_string());
                s += "\n";
            }
            for f in &sec.figures {
                s += &format!("![{}]({})\n\n*{}*\n\n", f.caption, f.src, f.caption);
            }
            if let Some(p) = &sec.pre {
                s += &format!("```\n{p}\n```\n\n");
            }
        }
        s
    }

    /// Writes the page to `path` (HTML for `.html`/`.htm`, else markdown),
    /// atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        let html = path.extension().is_some_and(|e| e == "html" || e == "htm");
        let body = if html { self.html()? } else { self.markdown() };
        Ok(crate::atomic::write_bytes(path, body.as_bytes())?)
    }
}

/// The folder a page at `path` links from.
pub fn page_dir(path: &Path) -> PathBuf {
    path.parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf()
}

/// `p` absolute, its longest existing ancestor resolved (links, `..`):
/// the same path whether or not the file exists yet (a figure not yet
/// committed, a report's folder).
fn absolute(p: &Path) -> PathBuf {
    let p = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    let mut rest = vec![];
    let mut a = p.as_path();
    loop {
        if let Ok(real) = std::fs::canonicalize(a) {
            return rest.iter().rev().fold(real, |acc, c| acc.join(c));
        }
        match (a.parent(), a.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                a = parent;
            }
            _ => return p,
        }
    }
}

/// One path segment of a link: its bytes, percent-encoded but for the
/// unreserved characters, so that a name that is not UTF-8 (or has spaces,
/// `#`, `?`) still links to its file.
fn encode(seg: &std::ffi::OsStr) -> String {
    #[cfg(unix)]
    let bytes = std::os::unix::ffi::OsStrExt::as_bytes(seg).to_vec();
    #[cfg(not(unix))]
    let bytes = seg.to_string_lossy().as_bytes().to_vec();
    let mut s = String::with_capacity(bytes.len());
    for b in bytes {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            s.push(b as char);
        } else {
            s += &format!("%{b:02X}");
        }
    }
    s
}

/// `file` relative to the folder `from` (with `..` where needed), as a
/// URL path (`/` separated, each segment percent-encoded): a link that
/// survives moving the folder with the file. Falls back to an absolute
/// `file://` URL when the two share no root.
pub fn relative(from: &Path, file: &Path) -> String {
    let (f, d) = (absolute(file), absolute(from));
    let fc: Vec<Component> = f.components().collect();
    let dc: Vec<Component> = d.components().collect();
    let common = fc.iter().zip(&dc).take_while(|(a, b)| a == b).count();
    let segs = |cs: &[Component]| -> Vec<String> {
        cs.iter()
            .filter(|c| matches!(c, Component::Normal(_)))
            .map(|c| encode(c.as_os_str()))
            .collect()
    };
    if common == 0 {
        return format!("file:///{}", segs(&fc).join("/"));
    }
    let mut parts: Vec<String> = vec!["..".into(); dc.len() - common];
    parts.extend(segs(&fc[common..]));
    parts.join("/")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn page() -> Page {
        Page {
            title: "t <&>".into(),
            intro: vec!["hello".into()],
            models: vec![ModelLine {
                name: "the paper's network".into(),
                file: "m.rvnt".into(),
                description: "3 inputs → 16".into(),
                params: 316,
            }],
            sections: vec![Section {
                heading: "Scores".into(),
                notes: vec!["no figures: --plots was not given".into()],
                tables: vec![Table {
                    heading: "FIT %".into(),
                    caption: "free run on test.csv".into(),
                    header: vec!["output".into(), "network free".into()],
                    rows: vec![vec!["u".into(), "91.2".into()]],
                }],
                figures: vec![Figure {
                    src: "figures/fig9.png".into(),
                    svg: "figures/fig9.svg".into(),
                    caption: "Fig. 9 — u on test.csv".into(),
                }],
                ..Default::default()
            }],
        }
    }

    #[test]
    fn the_html_has_header_cells_captions_and_escaped_text() {
        let h = page().html().unwrap();
        assert!(h.contains("<th>output</th><th>network free</th>"), "{h}");
        assert!(h.contains("<td>u</td><td>91.2</td>"));
        assert!(h.contains("<caption>free run on test.csv</caption>"));
        assert!(h.contains("<h3>FIT %</h3>"));
        assert!(h.contains("<figcaption>Fig. 9 — u on test.csv</figcaption>"));
        assert!(h.contains("src=\"figures/fig9.png\""));
        assert!(h.contains("class=\"note\">no figures"));
        assert!(h.contains("t &lt;&amp;&gt;"), "escaped title");
    }

    #[test]
    fn the_markdown_has_the_same_content() {
        let m = page().markdown();
        assert!(
            m.contains("| output | network free |") && m.contains("| u | 91.2 |"),
            "{m}"
        );
        assert!(m.contains("*free run on test.csv*") && m.contains("![Fig. 9"));
        assert!(m.contains("> no figures"));
    }

    #[test]
    fn links_are_relative_even_outside_the_report_folder() {
        let d = tempfile::tempdir().unwrap();
        let (rep, figs) = (d.path().join("out/report"), d.path().join("figs/a"));
        std::fs::create_dir_all(&rep).unwrap();
        std::fs::create_dir_all(&figs).unwrap();
        std::fs::write(figs.join("f.png"), b"x").unwrap();
        assert_eq!(relative(&rep, &figs.join("f.png")), "../../figs/a/f.png");
        std::fs::create_dir_all(rep.join("figures")).unwrap();
        std::fs::write(rep.join("figures/g.png"), b"x").unwrap();
        assert_eq!(relative(&rep, &rep.join("figures/g.png")), "figures/g.png");
        // Not there yet (staged): the same link.
        assert_eq!(
            relative(&rep, &rep.join("figures/new/h.png")),
            "figures/new/h.png"
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_name_that_is_not_utf8_is_linked_by_its_bytes() {
        use std::os::unix::ffi::OsStrExt;
        let d = tempfile::tempdir().unwrap();
        let figs = d.path().join(std::ffi::OsStr::from_bytes(b"p\xffd"));
        std::fs::create_dir_all(&figs).unwrap();
        assert_eq!(relative(d.path(), &figs.join("f 1.png")), "p%FFd/f%201.png");
    }
}

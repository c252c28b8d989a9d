//! Rendering a [`Table`]: Markdown (also what `dyad table` prints), CSV (numbers only, one
//! mean and one CI column per metric) and LaTeX (the paper's layout: column groups as
//! multicolumn headers, `mean $\pm$ CI`, `\textbf` for the best). The paper's published numbers
//! go into their own labelled block — a second Markdown table, a second LaTeX table, a separate
//! `<name>.paper.csv` — never into our rows.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{Cell, Column, Table, TableError};
use crate::metric::Direction;

/// Column labels: the metric's label and arrow; with `disambiguate`, a label that an earlier
/// group already used (`Div.` under Motion Quality and Interaction) is prefixed with its
/// group's label (Markdown and CSV have no group header row; LaTeX does).
pub fn column_labels(
    table: &Table,
    disambiguate: bool,
    text_of: impl Fn(&str) -> String,
    arrow: impl Fn(Direction) -> String,
) -> Vec<String> {
    let mut seen: Vec<String> = Vec::new();
    let mut out = Vec::new();
    for col in &table.columns {
        let group = table
            .def
            .groups
            .iter()
            .find(|g| g.ratio == col.ratio && g.metrics.contains(&col.metric))
            .map_or("", |g| g.label.as_str());
        let label = col.label();
        let text = if disambiguate && seen.contains(&label) && !group.is_empty() {
            format!("{group} {label}")
        } else {
            label.clone()
        };
        seen.push(label);
        out.push(format!("{}{}", text_of(&text), arrow(col.direction())));
    }
    out
}

fn number(c: Column, v: f64) -> String {
    format!("{:.*}", c.decimals(), v)
}

fn cell_text(m: Column, c: Option<Cell>, pm: &str) -> String {
    match c {
        Some(c) => format!("{}{pm}{}", number(m, c.mean), number(m, c.ci95)),
        None => "–".to_string(),
    }
}

fn legend(table: &Table) -> String {
    let mut s = String::new();
    let groups: Vec<String> = table
        .def
        .groups
        .iter()
        .filter(|g| !g.label.is_empty())
        .map(|g| {
            let names: Vec<String> = g
                .metrics
                .iter()
                .map(|&metric| {
                    Column {
                        metric,
                        ratio: g.ratio,
                    }
                    .label()
                })
                .collect();
            format!("{}: {}", g.label, names.join(", "))
        })
        .collect();
    if !groups.is_empty() {
        let text = groups.join("; ");
        let stop = if text.ends_with('.') { "" } else { "." };
        let _ = writeln!(s, "Column groups: {text}{stop}");
    }
    let seeds: Vec<String> = table
        .rows
        .iter()
        .map(|r| {
            let done = match r.sources.len() {
                0 => format!("{} no run yet", r.label),
                1 => format!("{} {}", r.label, r.seeds),
                runs => format!("{} {runs} runs x {} seeds", r.label, r.seeds / runs),
            };
            match r.missing.len() {
                0 => done,
                k => format!("{done}, {k} of {} runs missing", k + r.sources.len()),
            }
        })
        .collect();
    let pooled = table.rows.iter().any(|r| r.sources.len() > 1);
    let _ = writeln!(
        s,
        "Mean ± 95 % CI over generation seeds{} (seeds per row: {}); best value among non-GT rows \
         in bold; ↓ lower is better, ↑ higher is better{}.",
        if pooled {
            "; rows of several training runs: over the runs' means"
        } else {
            ""
        },
        seeds.join(", "),
        if table
            .columns
            .iter()
            .any(|c| c.direction() == Direction::Target)
        {
            ", ≈ closest to the ground truth (to 1 for a ratio / GT) is better"
        } else {
            ""
        }
    );
    let timed = table
        .columns
        .iter()
        .any(|c| c.metric == crate::Metric::InfTime && !c.ratio);
    for r in table.rows.iter().filter(|_| timed) {
        if let Some(t) = &r.inference_time {
            let _ = writeln!(
                s,
                "Inf.Time of {}: {} backend on {} ({} frames timed).",
                r.label, t.backend, t.device, t.frames
            );
        }
    }
    if let Some(n) = &table.def.note {
        let _ = writeln!(s, "{n}");
    }
    s
}

/// The Markdown table, its legend and the paper block.
pub fn markdown(table: &Table) -> String {
    let mut s = String::new();
    let labels = column_labels(table, true, str::to_string, |d| format!(" {}", d.arrow()));
    let _ = writeln!(s, "### {}\n", table.def.title);
    let _ = writeln!(s, "| | {} |", labels.join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(labels.len()));
    let best = table.best();
    for (i, r) in table.rows.iter().enumerate() {
        let cells: Vec<String> = table
            .columns
            .iter()
            .enumerate()
            .map(|(c, &m)| {
                let t = cell_text(m, r.cells[c], " ± ");
                if best[i][c] { format!("**{t}**") } else { t }
            })
            .collect();
        let _ = writeln!(s, "| {} | {} |", r.label, cells.join(" | "));
    }
    let _ = write!(s, "\n{}", legend(table));
    if let Some(p) = &table.def.paper {
        let _ = writeln!(
            s,
            "\n#### Published numbers (quoted from {}; not computed by dyad)\n",
            p.source
        );
        let _ = writeln!(s, "| | {} |", labels.join(" | "));
        let _ = writeln!(s, "|---|{}", "---:|".repeat(labels.len()));
        for r in &p.rows {
            let cells: Vec<String> = table
                .columns
                .iter()
                .map(|c| paper_value(r, *c).map_or("–".into(), |v| number(*c, v)))
                .collect();
            let _ = writeln!(s, "| {} | {} |", r.label, cells.join(" | "));
        }
    }
    s.push_str(&super::paired::markdown(
        table,
        &super::paired::compare(table),
    ));
    s
}

/// The paper's published value of a column (the paper has no ratios to the ground truth).
fn paper_value(row: &super::PaperRow, c: Column) -> Option<f64> {
    (!c.ratio)
        .then(|| row.values.get(&c.metric).copied())
        .flatten()
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// CSV of our rows: `row,ground_truth,seeds,<metric>_mean,<metric>_ci95,...,results`.
pub fn csv(table: &Table) -> String {
    let mut s = String::from("row,ground_truth,seeds");
    for c in &table.columns {
        let k = c.key();
        let _ = write!(s, ",{k}_mean,{k}_ci95");
    }
    s.push_str(",results\n");
    for r in &table.rows {
        let _ = write!(s, "{},{},{}", csv_field(&r.label), r.ground_truth, r.seeds);
        for c in &r.cells {
            match c {
                Some(c) => {
                    let _ = write!(s, ",{},{}", c.mean, c.ci95);
                }
                None => s.push_str(",,"),
            }
        }
        let sources: Vec<String> = r.sources.iter().map(|p| p.display().to_string()).collect();
        let _ = writeln!(s, ",{}", csv_field(&sources.join(";")));
    }
    s
}

/// CSV of the paper block: `row,<metric>,...`, or `None` without one.
pub fn paper_csv(table: &Table) -> Option<String> {
    let p = table.def.paper.as_ref()?;
    let mut s = String::from("row");
    for c in &table.columns {
        let _ = write!(s, ",{}", c.key());
    }
    s.push('\n');
    for r in &p.rows {
        s.push_str(&csv_field(&r.label));
        for c in &table.columns {
            s.push(',');
            if let Some(v) = paper_value(r, *c) {
                let _ = write!(s, "{v}");
            }
        }
        s.push('\n');
    }
    Some(s)
}

/// Escapes LaTeX's special characters in text.
pub fn latex_escape(s: &str) -> String {
    let mut out = String::new();
    for ch in s.chars() {
        match ch {
            '&' | '%' | '$' | '#' | '_' | '{' | '}' => {
                out.push('\\');
                out.push(ch);
            }
            '~' => out.push_str("\\textasciitilde{}"),
            '^' => out.push_str("\\textasciicircum{}"),
            '\\' => out.push_str("\\textbackslash{}"),
            '±' => out.push_str("$\\pm$"),
            _ => out.push(ch),
        }
    }
    out
}

fn latex_header(table: &Table, s: &mut String) {
    let spec: Vec<String> = table
        .def
        .groups
        .iter()
        .map(|g| "c".repeat(g.metrics.len()))
        .collect();
    let _ = writeln!(s, "  \\begin{{tabular}}{{l|{}}} \\hline", spec.join("|"));
    if table.def.groups.iter().any(|g| !g.label.is_empty()) {
        let n = table.def.groups.len();
        let heads: Vec<String> = table
            .def
            .groups
            .iter()
            .enumerate()
            .map(|(i, g)| {
                let bar = if i + 1 < n { "|" } else { "" };
                format!(
                    "\\multicolumn{{{}}}{{c{bar}}}{{{}}}",
                    g.metrics.len(),
                    latex_escape(&g.label)
                )
            })
            .collect();
        let _ = writeln!(s, "   & {} \\\\ \\hline", heads.join(" & "));
    }
    let labels: Vec<String> =
        column_labels(table, false, latex_escape, |d| d.latex_arrow().to_string());
    let _ = writeln!(s, "   & {} \\\\ \\hline", labels.join(" & "));
}

/// The LaTeX table(s): ours, then the paper block as a second table.
pub fn latex(table: &Table) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "% Generated by `dyad table` from results files; do not edit."
    );
    let _ = writeln!(s, "\\begin{{table}}[h]");
    let _ = writeln!(s, "  \\caption{{{}}}", latex_escape(&table.def.title));
    let _ = writeln!(s, "  \\resizebox{{\\columnwidth}}{{!}}{{%");
    latex_header(table, &mut s);
    let best = table.best();
    for (i, r) in table.rows.iter().enumerate() {
        if r.ground_truth {
            s.push_str("  \\hline\n");
        }
        let cells: Vec<String> = table
            .columns
            .iter()
            .enumerate()
            .map(|(c, &m)| {
                let t = match r.cells[c] {
                    Some(cell) => {
                        format!("{} $\\pm$ {}", number(m, cell.mean), number(m, cell.ci95))
                    }
                    None => "--".into(),
                };
                if best[i][c] {
                    format!("\\textbf{{{t}}}")
                } else {
                    t
                }
            })
            .collect();
        let _ = writeln!(
            s,
            "  {} & {} \\\\",
            latex_escape(&r.label),
            cells.join(" & ")
        );
    }
    s.push_str("  \\hline\n  \\end{tabular}}\n\\end{table}\n");
    if let Some(p) = &table.def.paper {
        let _ = writeln!(s, "\n\\begin{{table}}[h]");
        let _ = writeln!(
            s,
            "  \\caption{{Published numbers quoted from {} (not computed by dyad).}}",
            latex_escape(&p.source)
        );
        let _ = writeln!(s, "  \\resizebox{{\\columnwidth}}{{!}}{{%");
        latex_header(table, &mut s);
        for r in &p.rows {
            let cells: Vec<String> = table
                .columns
                .iter()
                .map(|c| paper_value(r, *c).map_or("--".into(), |v| number(*c, v)))
                .collect();
            let _ = writeln!(
                s,
                "  {} & {} \\\\",
                latex_escape(&r.label),
                cells.join(" & ")
            );
        }
        s.push_str("  \\hline\n  \\end{tabular}}\n\\end{table}\n");
    }
    s
}

/// Writes `<name>.md`, `<name>.csv`, `<name>.tex` (and `<name>.paper.csv` with a paper block)
/// into `dir`, atomically; returns the paths written.
pub fn write_all(table: &Table, dir: &Path) -> Result<Vec<PathBuf>, TableError> {
    let name = table.def.name.clone().unwrap_or_else(|| "table".into());
    std::fs::create_dir_all(dir).map_err(|source| TableError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files = vec![
        (format!("{name}.md"), markdown(table)),
        (format!("{name}.csv"), csv(table)),
        (format!("{name}.tex"), latex(table)),
    ];
    if let Some(p) = paper_csv(table) {
        files.push((format!("{name}.paper.csv"), p));
    }
    let mut written = Vec::new();
    for (file, text) in files {
        let path = dir.join(file);
        dyad_fs::atomic::write_atomic(&path, text.as_bytes()).map_err(|source| {
            TableError::Write {
                path: path.clone(),
                source,
            }
        })?;
        written.push(path);
    }
    Ok(written)
}

//! `dyad table <table.toml> [-o <dir>] [--overwrite] [--results-root <dir>]`: one of the paper's tables
//! from results files of `dyad eval` (`dyad_eval::table`). Prints the Markdown; with `-o`
//! also writes `<name>.md`, `<name>.csv`, `<name>.tex` (and `<name>.paper.csv` for the
//! quoted published numbers) into the directory.

use anyhow::Result;
use clap::Args;
use dyad_eval::table::{TableDef, load, load_partial, render};
use std::path::PathBuf;

const HELP: &str = "\
Table definitions live in experiments/tables/ (table2.toml .. table5.toml: the paper's
Tables 2-5; table5_extra.toml: further ablations). Each row names the results.json of one
`dyad eval` run; `ground_truth = true` reads that file's ground-truth block. Cells are
mean ± 95 % CI over generation seeds, each column's best non-GT value is bold, arrows say
which way is better, and the paper's published numbers are a separate labelled block.";

#[derive(Debug, Args)]
#[command(after_long_help = HELP)]
pub struct TableArgs {
    /// Table definition (TOML), e.g. experiments/tables/table3.toml.
    pub definition: PathBuf,
    /// Directory to write Markdown, CSV and LaTeX into (created if missing).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Directory that relative `results` paths of the definition start from.
    #[arg(long, default_value = ".")]
    pub results_root: PathBuf,
    /// Replace the table's files already in -o.
    #[arg(long)]
    pub overwrite: bool,
    /// Render what exists: results files not written yet (a benchmark still running) are left
    /// out and listed, instead of refusing the table. Paired comparisons use only the training
    /// seeds both rows have.
    #[arg(long)]
    pub partial: bool,
}

pub fn run(args: TableArgs) -> Result<()> {
    let def = TableDef::read(&args.definition)?;
    if let Some(dir) = &args.output {
        // The names `dyad_eval::table::render::write_all` writes.
        let name = def.name.clone().unwrap_or_else(|| "table".into());
        for ext in ["md", "csv", "tex", "paper.csv"] {
            let file = dir.join(format!("{name}.{ext}"));
            super::args::refuse_existing(&file, args.overwrite)?;
        }
    }
    let table = if args.partial {
        load_partial(def, &args.results_root)?
    } else {
        load(def, &args.results_root)?
    };
    for row in table.rows.iter().filter(|r| !r.missing.is_empty()) {
        eprintln!(
            "row `{}`: {} of {} results files not there yet (--partial), e.g. {}",
            row.label,
            row.missing.len(),
            row.missing.len() + row.sources.len(),
            row.missing[0].display()
        );
    }
    print!("{}", render::markdown(&table));
    match &args.output {
        Some(dir) => {
            for path in render::write_all(&table, dir)? {
                println!("wrote {}", path.display());
            }
        }
        None => println!("(add -o <dir> to write Markdown, CSV and LaTeX files)"),
    }
    Ok(())
}

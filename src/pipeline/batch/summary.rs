//! The batch's summary of its output tree as it is: `summary.json`
//! (`schemas/batch-summary.schema.json`) and `summary.html`, per clip its state (done,
//! incomplete, or failed and why, from its `failed.txt`), the outputs its stages made (the
//! files [`Stage::outputs`] names), its capture report's headline figures (read as a
//! [`Report`]) and its contact sheet.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::error::Result;
use crate::pipeline::batch::{Batch, ClipFailure, ClipPlan, Stage};
use crate::report::Report;

/// One clip's row of `summary.json`.
#[derive(Debug, Serialize)]
struct ClipRow {
    name: String,
    state: &'static str,
    error: Option<String>,
    grade: Option<crate::report::Grade>,
    joints: Option<usize>,
    rig_explains: Option<f64>,
    rig_beyond_one_similarity: Option<f64>,
    rig_rms_px: Option<f64>,
    contact_sheet: Option<String>,
    outputs: Vec<String>,
}

#[derive(Serialize)]
struct Summary<'a> {
    format: &'static str,
    version: u32,
    clips: &'a [ClipRow],
}

/// Writes `summary.json` and `summary.html` into the batch's output folder; returns the
/// failed clips.
pub fn write_summary(batch: &Batch) -> Result<Vec<ClipFailure>> {
    let rows: Vec<ClipRow> = batch.plans.iter().map(|p| clip_row(p, &batch.out)).collect();
    let failed =
        rows.iter().filter_map(|r| Some(ClipFailure { name: r.name.clone(), error: r.error.clone()? })).collect();
    let summary = Summary { format: "windcap-batch-summary", version: 1, clips: &rows };
    crate::output::write_json(&batch.out.join("summary.json"), &summary)?;
    let page = page(&rows);
    crate::output::write_atomic(&batch.out.join("summary.html"), |w| w.write_all(page.as_bytes()))?;
    Ok(failed)
}

fn clip_row(plan: &ClipPlan, out: &Path) -> ClipRow {
    let rel = |p: &Path| p.strip_prefix(out).unwrap_or(p).to_string_lossy().into_owned();
    let error = std::fs::read_to_string(plan.failure_file()).ok().map(|e| e.trim().to_string());
    let report: Option<Report> =
        std::fs::read_to_string(plan.capture_report()).ok().and_then(|t| serde_json::from_str(&t).ok());
    let rig = report.as_ref().map(|r| &r.fidelity.rig);
    let made: Vec<_> = Stage::ALL.iter().flat_map(|s| s.outputs(plan)).filter(|p| p.is_file()).collect();
    let sheet = Some(plan.contact_sheet()).filter(|p| made.contains(p)).map(|p| rel(&p));
    let state = match &error {
        Some(_) => "failed",
        None if plan.pending() => "incomplete",
        None => "done",
    };
    ClipRow {
        name: plan.name.clone(),
        state,
        error,
        grade: report.as_ref().map(|r| r.grade),
        joints: report.as_ref().map(|r| r.joints),
        rig_explains: rig.and_then(|r| r.explained),
        rig_beyond_one_similarity: rig.and_then(|r| r.beyond_one_similarity),
        rig_rms_px: rig.map(|r| r.rms_px),
        contact_sheet: sheet,
        outputs: made.iter().map(|p| rel(p)).collect(),
    }
}

/// The summary page: a card per clip with its contact sheet, figures and files.
fn page(rows: &[ClipRow]) -> String {
    let mut cards = String::new();
    for r in rows {
        let pct = |v: Option<f64>| v.map_or("-".into(), |v| format!("{:.0}%", 100.0 * v));
        let image = match &r.contact_sheet {
            Some(s) => format!("<img src=\"{}\" alt=\"{} contact sheet\">", html(s), html(&r.name)),
            None => "<p class=\"none\">no contact sheet</p>".into(),
        };
        let links: Vec<String> = r
            .outputs
            .iter()
            .map(|p| format!("<a href=\"{}\">{}</a>", html(p), html(p.rsplit('/').next().unwrap_or(p))))
            .collect();
        let _ = writeln!(
            cards,
            "<section class=\"{state}\"><h2>{}</h2><p class=\"state\">{state}{}</p>{image}<table>\
             <tr><th>capture</th><td>{}</td></tr><tr><th>joints</th><td>{}</td></tr>\
             <tr><th>motion the rig explains</th><td>{}</td></tr><tr><th>beyond one rigid plant</th><td>{}</td></tr>\
             <tr><th>residual, RMS</th><td>{}</td></tr></table><p class=\"files\">{}</p></section>",
            html(&r.name),
            r.error.as_deref().map_or(String::new(), |e| format!(": {}", html(e))),
            r.grade.map_or("-", |g| g.name()),
            r.joints.map_or("-".into(), |j| j.to_string()),
            pct(r.rig_explains),
            pct(r.rig_beyond_one_similarity),
            r.rig_rms_px.map_or("-".into(), |v| format!("{v:.2} px")),
            links.join(" "),
            state = r.state,
        );
    }
    let done = rows.iter().filter(|r| r.state == "done").count();
    let n = rows.len();
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>windcap batch: {done} of {n} clips done</title>\n\
         <style>body{{font:14px sans-serif;margin:24px;background:#f4f4f2}}section{{background:#fff;border-left:6px solid #4a4;\
         padding:12px 16px;margin:0 0 16px;display:inline-block;vertical-align:top;width:520px}}section.failed{{border-color:#c33}}\
         section.incomplete{{border-color:#ca3}}img{{max-width:100%;display:block;margin:8px 0}}th{{text-align:left;padding-right:12px;\
         font-weight:normal;color:#555}}.files a{{margin-right:8px}}.state{{font-weight:bold}}</style></head>\n\
         <body><h1>windcap batch: {done} of {n} clips done</h1>\n{cards}</body></html>\n"
    )
}

fn html(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

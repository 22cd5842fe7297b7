//! Scores labelings read as JSON, for the scikit-learn comparison
//! (`tools/scripts/ami_compare.py`).
//!
//! Input (a file named on the command line, or stdin): a JSON array of cases, each
//! `{"truth": [int...], "pred": [int...]}`. Output (stdout): a JSON array with, per case,
//! the entropies, MI, EMI, AMI and NMI under the four normalisations, ARI and purity.
//!
//! ```text
//! echo '[{"truth":[0,0,1,1],"pred":[0,0,1,2]}]' | cargo run -p egomap-eval --example ami_cli
//! ```

use std::io::Read;

use egomap_eval::{AverageMethod, Scores};
use serde_json::{json, Value};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut text = String::new();
    match std::env::args().nth(1) {
        Some(path) if path != "-" => text = std::fs::read_to_string(&path)?,
        _ => {
            std::io::stdin().read_to_string(&mut text)?;
        }
    }
    let cases: Vec<Value> = serde_json::from_str(&text)?;
    let mut out = Vec::with_capacity(cases.len());
    for (i, case) in cases.iter().enumerate() {
        let get = |key: &str| -> Result<Vec<i64>, String> {
            case.get(key)
                .and_then(Value::as_array)
                .ok_or_else(|| format!("case {i}: no array {key:?}"))?
                .iter()
                .map(|v| {
                    v.as_i64()
                        .ok_or_else(|| format!("case {i}: {key}: not an integer"))
                })
                .collect()
        };
        let s = Scores::from_labels(&get("truth")?, &get("pred")?)?;
        let mut ami = serde_json::Map::new();
        let mut nmi = serde_json::Map::new();
        for m in AverageMethod::ALL {
            ami.insert(m.as_str().into(), json!(s.ami.get(m)));
            nmi.insert(m.as_str().into(), json!(s.nmi.get(m)));
        }
        out.push(json!({
            "n": s.n,
            "h_truth": s.h_truth,
            "h_pred": s.h_pred,
            "mi": s.mi,
            "emi": s.emi,
            "ami": ami,
            "nmi": nmi,
            "ari": s.ari,
            "purity": s.purity,
        }));
    }
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}

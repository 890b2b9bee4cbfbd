//! The catalog of known faults the service serves and runs: `tests/faults/*.json` embedded in
//! the binary at compile time (by `build.rs`), or the case files of `catalog_dir` read at start.

use std::path::{Path, PathBuf};

use serde::Serialize;

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/catalog.rs"));
}

/// Lists the case files (`*.json`) of a directory, sorted.
pub fn list_cases(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(dir)?.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|e| e == "json")).collect();
    v.sort();
    Ok(v)
}

/// A case to run: its name and the text of its file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CaseText {
    /// File stem of the case.
    pub name: String,
    /// The case document (`{"description", "job", "expect"}`).
    pub text: String,
}

/// One case of the catalog.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct CatalogCase {
    /// Case name (the file stem).
    pub name: String,
    /// Why the case is there (the file's `description`).
    pub why: String,
    /// The job spec.
    #[schema(value_type = Object)]
    pub job: serde_json::Value,
    /// What the case expects (`verdict`, `findings`, `exact`).
    #[schema(value_type = Object)]
    pub expect: serde_json::Value,
    /// The file's text, as run.
    #[serde(skip)]
    pub text: String,
}

/// The catalog, sorted by name.
#[derive(Debug, Clone, Default)]
pub struct Catalog {
    /// The cases.
    pub cases: Vec<CatalogCase>,
}

impl Catalog {
    fn from_texts(texts: impl IntoIterator<Item = (String, String)>) -> anyhow::Result<Self> {
        let mut cases = Vec::new();
        for (name, text) in texts {
            let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("catalog case {name}: {e}"))?;
            let field = |k: &str| v.get(k).cloned().unwrap_or(serde_json::Value::Null);
            let why = v.get("description").and_then(|d| d.as_str()).unwrap_or_default().to_owned();
            cases.push(CatalogCase { name, why, job: field("job"), expect: field("expect"), text });
        }
        cases.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(Self { cases })
    }

    /// The catalog embedded at compile time (`tests/faults/*.json`).
    ///
    /// # Errors
    /// When an embedded file is not JSON (the build embeds what the folder holds).
    pub fn embedded() -> anyhow::Result<Self> {
        Self::from_texts(embedded::CATALOG.iter().map(|(n, t)| ((*n).to_owned(), (*t).to_owned())))
    }

    /// The case files (`*.json`) of a folder.
    ///
    /// # Errors
    /// When the folder or a file cannot be read, or a file is not JSON.
    pub fn from_dir(dir: &Path) -> anyhow::Result<Self> {
        let mut texts = Vec::new();
        for p in list_cases(dir).map_err(|e| anyhow::anyhow!("catalog_dir {}: {e}", dir.display()))? {
            let name = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            let text = std::fs::read_to_string(&p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
            texts.push((name, text));
        }
        if texts.is_empty() {
            anyhow::bail!("catalog_dir {}: no case files (*.json)", dir.display());
        }
        Self::from_texts(texts)
    }

    /// A case by name.
    pub fn get(&self, name: &str) -> Option<&CatalogCase> {
        self.cases.iter().find(|c| c.name == name)
    }

    /// A case as the runner takes it.
    pub fn text_of(c: &CatalogCase) -> CaseText {
        CaseText { name: c.name.clone(), text: c.text.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_catalog_is_the_folder() {
        let c = Catalog::embedded().unwrap();
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/faults");
        let files = list_cases(&dir).unwrap();
        assert_eq!(c.cases.len(), files.len());
        let one = c.get("seed001-config1").unwrap();
        assert_eq!(one.expect["verdict"], "loose_part");
        assert!(one.job["excitation"].is_object() && !one.why.is_empty());
        assert_eq!(Catalog::from_dir(&dir).unwrap().cases.len(), c.cases.len());
        assert!(Catalog::from_dir(&dir.join("nowhere")).is_err());
    }
}

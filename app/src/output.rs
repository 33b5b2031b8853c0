//! Output folders whose results are whole or absent.
//!
//! A command that writes results into `--out DIR` writes them first into a fresh temporary
//! folder beside it ([`Staging::new`]: `.DIR.tmp-PID-N` in `DIR`'s parent), and only when
//! everything has been written does [`Staging::commit`] put them in place:
//!
//! - if `DIR` does not exist, the temporary folder is renamed to `DIR` (one atomic step);
//! - if it exists, the files named in its manifest ([`MANIFEST`], what the previous run
//!   wrote) are replaced: the new files are renamed into `DIR` one by one, the old run's files
//!   that the new run did not write are removed, and the new manifest is written last. Other
//!   files in `DIR` (a user's notes, the `shard-K` folders of a sweep) are left alone.
//!
//! A run that fails, or is killed, before its commit leaves `DIR` as it was (the temporary
//! folder is removed when a failed run drops its [`Staging`]; a killed one leaves it behind,
//! under a name that starts with a dot and so matches no `shard-*` pattern). Every file is
//! written under a plain name directly in the temporary folder; a run that made a subfolder
//! there, or a manifest naming a path that is not a plain file name, is refused.

use std::path::{Path, PathBuf};

/// The manifest of an output folder: the files the last run wrote there, one JSON object
/// `{"format": …, "files": [names]}`.
pub const MANIFEST: &str = "manifest.json";

const MANIFEST_FORMAT: &str = "covariant output manifest, version 1";

/// The largest manifest read, in bytes.
const MAX_MANIFEST_BYTES: u64 = 16 << 20;

/// Whether `name` is a plain file name: not empty, not `.` or `..`, no path separator, no
/// control character.
fn plain(name: &str) -> bool {
    !name.is_empty()
        && name != "."
        && name != ".."
        && !name.contains(['/', '\\'])
        && !name.chars().any(char::is_control)
}

fn refuse(reason: String) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, reason)
}

/// A run's results on their way into an output folder (see the [module](self)).
#[derive(Debug)]
pub struct Staging {
    out: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl Staging {
    /// Creates the temporary folder beside `out` (and `out`'s parent, if missing).
    ///
    /// # Errors
    /// An `out` that exists and is not a folder, or a folder that cannot be created.
    pub fn new(out: &Path) -> std::io::Result<Staging> {
        if out.exists() && !out.is_dir() {
            return Err(refuse(format!(
                "{} exists and is not a folder",
                out.display()
            )));
        }
        // `.`, `..` or `/` have no name of their own: the folder they stand for has
        let out = if out.file_name().is_none() {
            std::fs::canonicalize(out)?
        } else {
            out.to_path_buf()
        };
        let name = out
            .file_name()
            .ok_or_else(|| refuse(format!("{} cannot be an output folder", out.display())))?
            .to_string_lossy()
            .into_owned();
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent)?;
        static COUNT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmp = parent.join(format!(".{name}.tmp-{}-{n}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir(&tmp)?;
        Ok(Staging {
            out,
            tmp,
            committed: false,
        })
    }

    /// The folder to write the results into.
    pub fn dir(&self) -> &Path {
        &self.tmp
    }

    /// The output folder.
    pub fn out(&self) -> &Path {
        &self.out
    }

    /// Puts the results in place (see the [module](self)) and returns the names of the files
    /// written, the manifest last.
    ///
    /// # Errors
    /// A subfolder in the temporary folder, a manifest in `out` that is not one or names a
    /// path outside it, or an I/O error.
    pub fn commit(mut self) -> std::io::Result<Vec<String>> {
        let mut files = Vec::new();
        for entry in std::fs::read_dir(&self.tmp)? {
            let entry = entry?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if !entry.file_type()?.is_file() || !plain(&name) {
                return Err(refuse(format!(
                    "the run wrote {:?}, which is not a plain file of its output folder",
                    crate::input::clip(&name, 60)
                )));
            }
            if name == MANIFEST {
                return Err(refuse(format!("the run wrote its own {MANIFEST}")));
            }
            files.push(name);
        }
        files.sort();
        let manifest = serde_json::json!({ "format": MANIFEST_FORMAT, "files": files });
        let text = format!(
            "{}\n",
            serde_json::to_string_pretty(&manifest).map_err(std::io::Error::other)?
        );
        if !self.out.exists() {
            std::fs::write(self.tmp.join(MANIFEST), text)?;
            std::fs::rename(&self.tmp, &self.out)?;
            self.committed = true;
            files.push(MANIFEST.into());
            return Ok(files);
        }
        let old = previous_files(&self.out)?;
        for f in &files {
            std::fs::rename(self.tmp.join(f), self.out.join(f))?;
        }
        for f in old.iter().filter(|f| !files.contains(f)) {
            match std::fs::remove_file(self.out.join(f)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
                _ => {}
            }
        }
        let part = self.tmp.join(MANIFEST);
        std::fs::write(&part, text)?;
        std::fs::rename(&part, self.out.join(MANIFEST))?;
        std::fs::remove_dir(&self.tmp)?;
        self.committed = true;
        files.push(MANIFEST.into());
        Ok(files)
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// The files the manifest of `out` lists (none without a manifest).
fn previous_files(out: &Path) -> std::io::Result<Vec<String>> {
    let path = out.join(MANIFEST);
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = crate::input::read_input(&path, MAX_MANIFEST_BYTES)?;
    let bad = || {
        refuse(format!(
            "{} is not a covariant manifest: remove it, or choose another --out",
            path.display()
        ))
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|_| bad())?;
    if v["format"] != MANIFEST_FORMAT {
        return Err(bad());
    }
    let files = v["files"].as_array().ok_or_else(bad)?;
    files
        .iter()
        .map(|f| match f.as_str() {
            Some(name) if plain(name) && name != MANIFEST => Ok(name.to_string()),
            _ => Err(refuse(format!(
                "{} names {}, which is not a plain file of the folder",
                path.display(),
                crate::input::clip(&f.to_string(), 60)
            ))),
        })
        .collect()
}

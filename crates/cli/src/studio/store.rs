//! The photos the editor has open: analysed once, kept in memory under random ids, the least
//! recently used forgotten first (the photo given on the command line last of all). Ids are
//! drawn at random so one page cannot guess another's photos, and they are only ever map keys,
//! never paths.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use super::engine::Analysis;
use super::preview::Preview;

/// One open photo: the analysis (full resolution) and its preview textures.
pub struct Entry {
    /// The library's analysis (shared by the previews of one photo at several sizes).
    pub analysis: Arc<Analysis>,
    /// The textures the shader reads.
    pub preview: Preview,
    /// The photo's name for the files it exports (a safe file stem, see [`safe_stem`]).
    pub name: String,
}

/// The open photos.
pub struct Store {
    cap: usize,
    inner: Mutex<Inner>,
}

struct Inner {
    /// Least recently used first.
    entries: VecDeque<(String, Arc<Entry>)>,
    initial: Option<String>,
}

impl Store {
    /// A store keeping at most `cap` photos.
    pub fn new(cap: usize) -> Store {
        Store {
            cap: cap.max(1),
            inner: Mutex::new(Inner {
                entries: VecDeque::new(),
                initial: None,
            }),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        // A panic in another request must not take the whole editor down: the data behind the
        // lock is a list of immutable entries, always consistent.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Keeps `entry` under `id`, forgetting the least recently used photo when full (the photo
    /// given on the command line only when it is the only other one).
    pub fn insert(&self, id: String, entry: Entry) -> Arc<Entry> {
        let entry = Arc::new(entry);
        let mut g = self.lock();
        while g.entries.len() >= self.cap {
            let initial = g.initial.clone();
            let victim = g
                .entries
                .iter()
                .position(|(k, _)| Some(k) != initial.as_ref())
                .unwrap_or(0);
            g.entries.remove(victim);
        }
        g.entries.push_back((id, entry.clone()));
        entry
    }

    /// Puts `entry` in place of the photo under `id` (a preview at another size), as used now;
    /// `false` when `id` is no longer open.
    pub fn replace(&self, id: &str, entry: Entry) -> bool {
        let mut g = self.lock();
        match g.entries.iter().position(|(k, _)| k == id) {
            Some(i) => {
                g.entries.remove(i);
                g.entries.push_back((id.to_string(), Arc::new(entry)));
                true
            }
            None => false,
        }
    }

    /// The photo under `id`, which counts as a use (it moves to the end of the eviction order).
    pub fn get(&self, id: &str) -> Option<Arc<Entry>> {
        let mut g = self.lock();
        let i = g.entries.iter().position(|(k, _)| k == id)?;
        let item = g.entries.remove(i)?;
        let e = item.1.clone();
        g.entries.push_back(item);
        Some(e)
    }

    /// Marks `id` as the photo given on the command line.
    pub fn set_initial(&self, id: String) {
        self.lock().initial = Some(id);
    }

    /// The id of the photo given on the command line, while it is still open.
    pub fn initial(&self) -> Option<String> {
        let g = self.lock();
        let id = g.initial.clone()?;
        g.entries.iter().any(|(k, _)| *k == id).then_some(id)
    }
}

/// A file stem that is safe in a `Content-Disposition` header and on any file system: the name's
/// last path component without its extension, ASCII letters, digits, `-`, `_` and `.` kept (others
/// become `_`), at most 80 characters, `photo` when nothing is left.
pub fn safe_stem(name: &str) -> String {
    let last = name.rsplit(['/', '\\']).next().unwrap_or("");
    let stem = match last.rfind('.') {
        Some(i) if i > 0 => &last[..i],
        _ => last,
    };
    let mut out: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .take(80)
        .collect();
    while out.starts_with('.') {
        out.remove(0);
    }
    if out.is_empty() {
        "photo".into()
    } else {
        out
    }
}

#[cfg(test)]
mod tests {
    use super::safe_stem;

    #[test]
    fn stems_are_safe() {
        assert_eq!(safe_stem("portrait.jpg"), "portrait");
        assert_eq!(safe_stem("/home/x/IMG 0042.JPG"), "IMG_0042");
        assert_eq!(safe_stem("..\\..\\evil\".png"), "evil_");
        assert_eq!(safe_stem("a\r\nb.png"), "a__b");
        assert_eq!(safe_stem(""), "photo");
        assert_eq!(safe_stem(".hidden"), "hidden");
        assert_eq!(safe_stem("über.tif"), "_ber");
    }
}

//! The object models a process holds in memory: at most a budget of bytes of them, the least
//! recently used given up first ([`ModelCache`]).
//!
//! A database of real size holds far more objects than a worker's memory: kept forever, every
//! model a worker ever drew would stay (a worker over the whole of Waymo's training split would
//! grow without end). What the cache holds never changes a sample: a model given up is read and
//! built again, the same to the byte, when it is drawn again.

use crate::raster::ObjectLevels;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};

/// Object models a process holds unless told otherwise (`[recompose] model_cache_mb`).
pub const DEFAULT_MODEL_CACHE_BYTES: usize = 256 << 20;

/// Object models by database index, at most `budget_bytes` of them in all (counting the levels
/// of detail built so far), least recently used out first; the newest always stays.
pub(crate) struct ModelCache {
    budget_bytes: usize,
    state: Mutex<State>,
}

#[derive(Default)]
struct State {
    /// Per object: its model and the tick of its last use.
    entries: HashMap<usize, (Arc<ObjectLevels>, u64)>,
    tick: u64,
}

impl ModelCache {
    pub(crate) fn new(budget_bytes: usize) -> Self {
        Self { budget_bytes, state: Mutex::default() }
    }

    /// The same cache with another budget (what it holds is kept, and trimmed at the next miss).
    pub(crate) fn with_budget(self, budget_bytes: usize) -> Self {
        Self { budget_bytes, ..self }
    }

    /// Object `i`'s model: held, or made by `make` (outside the lock, so that threads build
    /// different models at once) and held.
    pub(crate) fn get<E>(
        &self,
        i: usize,
        make: impl FnOnce() -> Result<ObjectLevels, E>,
    ) -> Result<Arc<ObjectLevels>, E> {
        {
            let mut s = self.lock();
            s.tick += 1;
            let tick = s.tick;
            if let Some((m, used)) = s.entries.get_mut(&i) {
                *used = tick;
                return Ok(m.clone());
            }
        }
        let made = Arc::new(make()?);
        let mut s = self.lock();
        s.tick += 1;
        let tick = s.tick;
        // Another thread may have made it meanwhile: theirs is the same, and is kept (as used now).
        let m = s.entries.entry(i).and_modify(|e| e.1 = tick).or_insert((made, tick)).0.clone();
        self.trim(&mut s, i);
        Ok(m)
    }

    /// The models held and their bytes (levels built so far included).
    pub(crate) fn held(&self) -> (usize, usize) {
        let s = self.lock();
        (s.entries.len(), s.entries.values().map(|(m, _)| m.heap_bytes()).sum())
    }

    /// Give up the least recently used models until the rest fit the budget; `keep` stays.
    /// Each model's bytes are read once (other threads may be building its levels meanwhile).
    /// A pass over every model held, at each miss: far cheaper than the model read that caused it.
    fn trim(&self, s: &mut State, keep: usize) {
        let mut held: Vec<(u64, usize, usize)> =
            s.entries.iter().map(|(k, (m, used))| (*used, *k, m.heap_bytes())).collect();
        let mut total: usize = held.iter().map(|h| h.2).sum();
        if total <= self.budget_bytes {
            return;
        }
        held.sort_unstable();
        for (_, k, bytes) in held {
            if total <= self.budget_bytes {
                break;
            }
            if k != keep {
                s.entries.remove(&k);
                total = total.saturating_sub(bytes);
            }
        }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic elsewhere while the lock was held leaves the map whole: keep using it.
        self.state.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ringaug_db::{ModelParams, ObjectModel};

    /// A model of `n` points on one camera's grid, `n` × 25 bytes.
    fn model(n: usize) -> ObjectLevels {
        let m = ObjectModel {
            points: vec![[0.0, 0.0, 10.0]; n],
            colours: vec![[1, 2, 3]; n],
            footprints_m: vec![0.01; n],
            pixels: (0..n).map(|i| [0, i as u16, 0]).collect(),
            ..ObjectModel::default()
        };
        ObjectLevels::new(m, ModelParams::default())
    }

    #[test]
    fn the_cache_keeps_the_recently_used_models_within_its_budget_and_makes_a_given_up_one_again() {
        // Four models of 1000 bytes each in a budget of 2500: two stay.
        let cache = ModelCache::new(2500);
        let mut made = Vec::new();
        let get = |i: usize, made: &mut Vec<usize>| {
            cache
                .get(i, || {
                    made.push(i);
                    Ok::<_, ()>(model(40))
                })
                .unwrap()
        };
        for i in 0..4 {
            get(i, &mut made);
        }
        assert_eq!(made, [0, 1, 2, 3], "each model is made once on first use");
        // 2 and 3 are held (the least recently used, 0 and 1, were given up).
        get(3, &mut made);
        get(2, &mut made);
        assert_eq!(made, [0, 1, 2, 3], "held models are not made again");
        get(0, &mut made);
        assert_eq!(made, [0, 1, 2, 3, 0], "a model given up is made again");
        // 0 came in, 3 (used before 2) went out.
        get(2, &mut made);
        get(3, &mut made);
        assert_eq!(made, [0, 1, 2, 3, 0, 3]);
        let (n, bytes) = cache.held();
        assert!(n == 2 && bytes <= 2500, "{n} models, {bytes} bytes held");
    }

    #[test]
    fn levels_built_on_demand_are_the_eagerly_built_levels_and_count_in_the_bytes() {
        // A 30 × 20 grid of source pixels on one camera, a depth step down the middle.
        let pixels: Vec<[u16; 3]> = (0..20u16).flat_map(|r| (0..30u16).map(move |c| [1, c, r])).collect();
        let m = ObjectModel {
            points: pixels.iter().map(|p| [f32::from(p[1]) * 0.01, f32::from(p[2]) * 0.01, 10.0]).collect(),
            colours: pixels.iter().map(|p| [p[1] as u8 * 8, p[2] as u8 * 12, 7]).collect(),
            footprints_m: pixels.iter().map(|p| if p[1] < 15 { 0.01 } else { 0.02 }).collect(),
            pixels,
            ..ObjectModel::default()
        };
        let params = ModelParams::default();
        // What the levels were before they were built on demand: every stride decimated, up to
        // the first that holds no point.
        let eager: Vec<ObjectModel> = std::iter::once(m.meshed(&params))
            .chain(
                crate::raster::LOD_STRIDES[1..]
                    .iter()
                    .map(|&(n, d)| m.decimated_by(n, d, &params))
                    .take_while(|l| !l.points.is_empty()),
            )
            .collect();
        let levels = ObjectLevels::new(m.clone(), params);
        assert_eq!(levels.len(), eager.len());
        let bare = levels.heap_bytes();
        for (k, want) in eager.iter().enumerate().rev() {
            assert_eq!(levels.level(k), Some(want), "level {k}");
        }
        assert!(levels.level(eager.len()).is_none());
        let built: usize = eager.iter().map(|l| ObjectLevels::new(l.clone(), params).heap_bytes()).sum();
        assert_eq!(levels.heap_bytes(), bare + built, "the levels built count in the bytes");
        assert!(!eager[0].triangles.is_empty() && eager[0].triangles != eager[1].triangles);
    }

    #[test]
    fn the_newest_model_stays_even_beyond_the_budget_and_errors_are_not_held() {
        let cache = ModelCache::new(10);
        let a = cache.get(7, || Ok::<_, ()>(model(40))).unwrap();
        assert_eq!(cache.held().0, 1);
        assert!(cache.get(8, || Err::<ObjectLevels, _>("unreadable")).is_err());
        assert_eq!(cache.held().0, 1, "a model that could not be made is not held");
        let b = cache.get(7, || -> Result<ObjectLevels, ()> { panic!("held, not made again") }).unwrap();
        assert!(Arc::ptr_eq(&a, &b));
    }
}

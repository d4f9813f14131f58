//! `I/N`: which share of a job a process takes (`ringaug build --shard`, `ringaug epochs --shard`).

/// Shard `index` of `count` (0 ≤ index < count): the items whose position ≡ `index` mod `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 0-based.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
}

/// A shard that is not `I/N` with 0 ≤ I < N.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("--shard {given}: expected I/N with 0 <= I < N, e.g. 0/4")]
pub struct ShardError {
    /// What was given.
    pub given: String,
}

impl Shard {
    /// The whole job.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Whether item `position` belongs to this shard.
    pub fn owns(&self, position: u64) -> bool {
        position % self.count as u64 == self.index as u64
    }
}

impl std::str::FromStr for Shard {
    type Err = ShardError;
    /// `I/N`, 0 ≤ I < N (spaces around the numbers allowed).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ShardError { given: s.to_string() };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_refuse_by_name() {
        assert_eq!("1/4".parse(), Ok(Shard { index: 1, count: 4 }));
        assert_eq!(" 0 / 1 ".parse(), Ok(Shard::ALL));
        for bad in ["2/2", "1/0", "-1/3", "1", "a/b", "1/2/3", ""] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains(&format!("--shard {bad}:")), "{e}");
        }
        let s = Shard { index: 1, count: 3 };
        assert_eq!((0..7).filter(|p| s.owns(*p)).collect::<Vec<_>>(), [1, 4]);
    }
}

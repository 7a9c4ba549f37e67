//! Compact letter display (Piepho 2004, insert-absorb): groups that share a letter are not
//! significantly different. Why a module of its own: the letters are what a reader of the
//! board sees, so they must be deterministic: groups are ordered by mean (descending, ties by
//! name), pairs are processed in that order, and letters are assigned to columns in order of
//! their best group, so "a" always marks the best method.

use thiserror::Error;

/// Upper bound on the number of letter columns (insert-absorb can blow up on adversarial
/// significance patterns; real tables have a handful).
pub const MAX_COLUMNS: usize = 4096;

/// Why no letters could be assigned.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LettersError {
    #[error("means and names differ in length ({means} vs {names})")]
    LengthMismatch { means: usize, names: usize },
    #[error("the letter display needs more than {MAX_COLUMNS} letters")]
    TooManyLetters,
}

/// The `i`-th letter: a-z, A-Z, then consecutive code points from U+0100.
fn letter(i: usize) -> char {
    const LOWER: &[u8; 26] = b"abcdefghijklmnopqrstuvwxyz";
    const UPPER: &[u8; 26] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZ";
    match i {
        0..26 => char::from(LOWER[i]),
        26..52 => char::from(UPPER[i - 26]),
        _ => u32::try_from(0x100 + i - 52)
            .ok()
            .and_then(char::from_u32)
            .unwrap_or('?'),
    }
}

/// Letters for each group (in the caller's order). `significant(i, j)` says whether groups
/// `i` and `j` differ; it is only asked for `i != j` and must be symmetric.
pub fn compact_letters(
    means: &[f64],
    names: &[&str],
    significant: impl Fn(usize, usize) -> bool,
) -> Result<Vec<String>, LettersError> {
    if means.len() != names.len() {
        return Err(LettersError::LengthMismatch {
            means: means.len(),
            names: names.len(),
        });
    }
    let n = means.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    // Display order: best mean first, ties by name, then by index.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        means[b]
            .total_cmp(&means[a])
            .then_with(|| names[a].cmp(names[b]))
            .then_with(|| a.cmp(&b))
    });
    let mut columns = Columns::new(n);
    for a in 0..n {
        for b in a + 1..n {
            if significant(order[a], order[b]) {
                columns.separate(a, b)?;
            }
        }
    }
    // Letters follow the columns' best members: the column holding the best group is "a".
    let mut columns = columns.into_membership();
    columns.sort();
    columns.reverse(); // `true > false`, so reversed lexicographic order puts early members first.
    let mut out = vec![String::new(); n];
    for (ci, col) in columns.iter().enumerate() {
        for (pos, &member) in col.iter().enumerate() {
            if member {
                out[order[pos]].push(letter(ci));
            }
        }
    }
    Ok(out)
}

/// A set of bits over display positions (or over column slots).
type Bits = Vec<u64>;

fn bit(bits: &[u64], i: usize) -> bool {
    bits.get(i / 64).is_some_and(|w| w >> (i % 64) & 1 == 1)
}

fn set_bit(bits: &mut Bits, i: usize, on: bool) {
    if bits.len() <= i / 64 {
        bits.resize(i / 64 + 1, 0);
    }
    if let Some(w) = bits.get_mut(i / 64) {
        if on {
            *w |= 1 << (i % 64);
        } else {
            *w &= !(1 << (i % 64));
        }
    }
}

/// The set bits, in increasing order.
fn members(bits: &[u64]) -> impl Iterator<Item = usize> + '_ {
    bits.iter().enumerate().flat_map(|(wi, &word)| {
        let mut w = word;
        std::iter::from_fn(move || {
            (w != 0).then(|| {
                let i = w.trailing_zeros() as usize;
                w &= w - 1;
                wi * 64 + i
            })
        })
    })
}

/// Whether every bit of `a` is set in `b` (missing words of `b` are zero).
fn is_subset(a: &[u64], b: &[u64]) -> bool {
    a.iter()
        .enumerate()
        .all(|(i, x)| x & !b.get(i).copied().unwrap_or(0) == 0)
}

/// The letter columns as insert-absorb keeps them: a set of columns (each a set of display
/// positions), none contained in another. Each column sits in a slot; `holding[p]` is the
/// set of slots whose column holds position `p`, so the columns a pair splits are found
/// without looking at the others.
///
/// Insert-absorb rewrites its list of columns at every significant pair and keeps the list's
/// maximal members; only the *set* reaches the letters (they are sorted at the end), so this
/// keeps the set and updates it in place. Splitting a column `c` holding `a` and `b` into
/// `c - a` and `c - b` cannot make any other column absorbable (it was not inside `c`, so it
/// is not inside a part of `c`): only the new parts are checked, against every column.
struct Columns {
    slots: Vec<Option<Bits>>,
    free: Vec<usize>,
    holding: Vec<Bits>,
    live: usize,
}

impl Columns {
    /// One column holding all `n` positions.
    fn new(n: usize) -> Columns {
        let mut all = vec![0u64; n.div_ceil(64)];
        for p in 0..n {
            set_bit(&mut all, p, true);
        }
        let mut columns = Columns {
            slots: Vec::new(),
            free: Vec::new(),
            holding: vec![Vec::new(); n],
            live: 0,
        };
        columns.insert(all);
        columns
    }

    fn insert(&mut self, col: Bits) {
        let slot = self.free.pop().unwrap_or(self.slots.len());
        for p in members(&col) {
            if let Some(holding) = self.holding.get_mut(p) {
                set_bit(holding, slot, true);
            }
        }
        if slot == self.slots.len() {
            self.slots.push(Some(col));
        } else if let Some(s) = self.slots.get_mut(slot) {
            *s = Some(col);
        }
        self.live += 1;
    }

    /// Whether `part` lies inside a kept column. Such a column holds `part`'s first two
    /// members, so only the columns holding both are looked at.
    fn inside_kept(&self, part: &[u64]) -> bool {
        let mut m = members(part);
        let (Some(first), second) = (m.next(), m.next()) else {
            return true; // an empty part is inside anything; `new` never makes one
        };
        let (Some(h1), h2) = (
            self.holding.get(first),
            second.and_then(|s| self.holding.get(s)),
        ) else {
            return false;
        };
        let candidates: Bits = match h2 {
            Some(h2) => h1.iter().zip(h2).map(|(x, y)| x & y).collect(),
            None => h1.clone(),
        };
        members(&candidates).any(|slot| {
            self.slots
                .get(slot)
                .and_then(Option::as_ref)
                .is_some_and(|c| is_subset(part, c))
        })
    }

    /// Insert-absorb for one significant pair: every column holding both `a` and `b` is split
    /// into one without `a` and one without `b`, and parts contained in another column (or
    /// equal to one kept already) are dropped.
    fn separate(&mut self, a: usize, b: usize) -> Result<(), LettersError> {
        let (Some(ha), Some(hb)) = (self.holding.get(a), self.holding.get(b)) else {
            return Ok(());
        };
        let both: Bits = ha.iter().zip(hb).map(|(x, y)| x & y).collect();
        let both: Vec<usize> = members(&both).collect();
        if both.is_empty() {
            return Ok(());
        }
        // The parents leave their slots (their `holding` bits are stale until the slots are
        // refilled, and `inside_kept` skips empty slots).
        let mut parts = Vec::with_capacity(2 * both.len());
        for &slot in &both {
            if let Some(col) = self.slots.get_mut(slot).and_then(Option::take) {
                let mut without_a = col.clone();
                set_bit(&mut without_a, a, false);
                let mut without_b = col;
                set_bit(&mut without_b, b, false);
                parts.push((slot, a, without_a));
                parts.push((slot, b, without_b));
                self.live -= 1;
            }
        }
        // Which parts stay: inside no other column, and inside no other part (of two equal
        // parts, the first stays).
        let keep: Vec<bool> = parts
            .iter()
            .enumerate()
            .map(|(i, (_, _, part))| {
                !self.inside_kept(part)
                    && !parts.iter().enumerate().any(|(j, (_, _, other))| {
                        j != i && is_subset(part, other) && (part != other || j < i)
                    })
            })
            .collect();
        // A kept part goes back into its parent's slot where it can (its `holding` bits are
        // the parent's less the one dropped position); a second kept part takes a new slot.
        let mut refilled = vec![false; self.slots.len()];
        for ((slot, dropped, part), keep) in parts.into_iter().zip(keep) {
            if !keep {
                continue;
            }
            if refilled.get(slot).copied() == Some(false) {
                if let Some(h) = self.holding.get_mut(dropped) {
                    set_bit(h, slot, false);
                }
                if let Some(s) = self.slots.get_mut(slot) {
                    *s = Some(part);
                }
                if let Some(r) = refilled.get_mut(slot) {
                    *r = true;
                }
                self.live += 1;
            } else {
                self.insert(part);
            }
        }
        // A parent none of whose parts stayed: clear its `holding` bits and free its slot.
        for slot in both {
            if refilled.get(slot).copied() == Some(false) {
                let mut parent_members = Vec::new();
                for (p, h) in self.holding.iter().enumerate() {
                    if bit(h, slot) {
                        parent_members.push(p);
                    }
                }
                for p in parent_members {
                    if let Some(h) = self.holding.get_mut(p) {
                        set_bit(h, slot, false);
                    }
                }
                self.free.push(slot);
            }
        }
        if self.live > MAX_COLUMNS {
            return Err(LettersError::TooManyLetters);
        }
        Ok(())
    }

    /// The columns as membership vectors over display positions, in slot order.
    fn into_membership(self) -> Vec<Vec<bool>> {
        let n = self.holding.len();
        self.slots
            .into_iter()
            .flatten()
            .map(|col| (0..n).map(|p| bit(&col, p)).collect())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(means: &[f64], sig_pairs: &[(usize, usize)]) -> Vec<String> {
        let names: Vec<String> = (0..means.len()).map(|i| format!("m{i}")).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let sig = |i: usize, j: usize| sig_pairs.contains(&(i, j)) || sig_pairs.contains(&(j, i));
        compact_letters(means, &names, sig).unwrap()
    }

    #[test]
    fn no_differences_share_one_letter() {
        assert_eq!(run(&[3.0, 2.0, 1.0], &[]), ["a", "a", "a"]);
    }

    #[test]
    fn all_different_get_distinct_letters_best_first() {
        assert_eq!(
            run(&[1.0, 3.0, 2.0], &[(0, 1), (0, 2), (1, 2)]),
            ["c", "a", "b"]
        );
    }

    #[test]
    fn overlapping_groups() {
        // 0 > 1 > 2 > 3 in mean; only the extremes and 0-2, 1-3 differ.
        let l = run(&[4.0, 3.0, 2.0, 1.0], &[(0, 3), (0, 2), (1, 3)]);
        assert_eq!(l, ["a", "ab", "bc", "c"]);
    }

    #[test]
    fn shared_letter_iff_not_significant() {
        // Every pair that is not significant shares a letter; every significant one does not.
        let sig_pairs = [(0, 4), (1, 4), (0, 3), (2, 4)];
        let means = [5.0, 4.0, 3.0, 2.0, 1.0];
        let l = run(&means, &sig_pairs);
        for i in 0..5 {
            for j in i + 1..5 {
                let share = l[i].chars().any(|c| l[j].contains(c));
                let sig = sig_pairs.contains(&(i, j));
                assert_eq!(share, !sig, "{i} {j}: {l:?}");
            }
        }
    }

    /// Insert-absorb as first written (Piepho 2004 step by step, the whole list rewritten at
    /// every pair): the reference the incremental `Columns` must match letter for letter.
    fn reference(
        means: &[f64],
        names: &[&str],
        significant: impl Fn(usize, usize) -> bool,
    ) -> Result<Vec<String>, LettersError> {
        let n = means.len();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| {
            means[b]
                .total_cmp(&means[a])
                .then_with(|| names[a].cmp(names[b]))
                .then_with(|| a.cmp(&b))
        });
        let absorb = |columns: Vec<Vec<bool>>| {
            let subset = |a: &[bool], b: &[bool]| a.iter().zip(b).all(|(&x, &y)| !x || y);
            let mut keep = Vec::new();
            for (i, col) in columns.iter().enumerate() {
                let absorbed = columns
                    .iter()
                    .enumerate()
                    .any(|(j, other)| j != i && subset(col, other) && (col != other || j < i));
                if !absorbed {
                    keep.push(col.clone());
                }
            }
            keep
        };
        let mut columns: Vec<Vec<bool>> = vec![vec![true; n]];
        for a in 0..n {
            for b in a + 1..n {
                if !significant(order[a], order[b]) {
                    continue;
                }
                let mut next = Vec::new();
                for col in columns {
                    if col[a] && col[b] {
                        let mut without_a = col.clone();
                        without_a[a] = false;
                        let mut without_b = col;
                        without_b[b] = false;
                        next.push(without_a);
                        next.push(without_b);
                    } else {
                        next.push(col);
                    }
                }
                columns = absorb(next);
                if columns.len() > MAX_COLUMNS {
                    return Err(LettersError::TooManyLetters);
                }
            }
        }
        columns.sort();
        columns.reverse();
        let mut out = vec![String::new(); n];
        for (ci, col) in columns.iter().enumerate() {
            for (pos, &member) in col.iter().enumerate() {
                if member {
                    out[order[pos]].push(letter(ci));
                }
            }
        }
        Ok(out)
    }

    #[test]
    fn the_incremental_columns_give_the_reference_letters() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        for case in 0..400 {
            // Small arbitrary patterns, and larger ones shaped like HSD results (means far
            // apart differ, near ones mostly not, with exceptions), past 64 positions.
            let n = if case % 10 == 0 {
                rng.gen_range(40..90)
            } else {
                rng.gen_range(1..12)
            };
            let means: Vec<f64> = (0..n).map(|_| f64::from(rng.gen_range(0..20u8))).collect();
            let names: Vec<String> = (0..n).map(|i| format!("m{i}")).collect();
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            let reach = rng.gen_range(0.5..6.0);
            let mut sig = vec![vec![false; n]; n];
            for i in 0..n {
                for j in i + 1..n {
                    let far = (means[i] - means[j]).abs() > reach;
                    let s = if n > 12 {
                        far ^ rng.gen_bool(0.03)
                    } else {
                        rng.gen_bool(0.5)
                    };
                    sig[i][j] = s;
                    sig[j][i] = s;
                }
            }
            let f = |i: usize, j: usize| sig[i][j];
            let got = compact_letters(&means, &names, f);
            let want = reference(&means, &names, f);
            assert_eq!(got, want, "case {case}: n {n}");
        }
    }

    #[test]
    fn letters_beyond_the_alphabet() {
        assert_eq!(letter(0), 'a');
        assert_eq!(letter(25), 'z');
        assert_eq!(letter(26), 'A');
        assert_eq!(letter(51), 'Z');
        assert_eq!(letter(52), '\u{100}');
    }

    #[test]
    fn length_mismatch_is_an_error() {
        assert!(compact_letters(&[1.0], &[], |_, _| false).is_err());
    }
}

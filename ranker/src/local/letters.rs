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
    // Columns as membership vectors over display positions.
    let mut columns: Vec<Vec<bool>> = vec![vec![true; n]];
    for a in 0..n {
        for b in a + 1..n {
            if !significant(order[a], order[b]) {
                continue;
            }
            // Insert: split every column holding both.
            let mut next = Vec::with_capacity(columns.len() + 1);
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
    // Letters follow the columns' best members: the column holding the best group is "a".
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

/// Absorb: drop every column contained in another (of equal columns, the first is kept).
fn absorb(columns: Vec<Vec<bool>>) -> Vec<Vec<bool>> {
    let subset = |a: &[bool], b: &[bool]| a.iter().zip(b).all(|(&x, &y)| !x || y);
    let mut keep = Vec::with_capacity(columns.len());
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

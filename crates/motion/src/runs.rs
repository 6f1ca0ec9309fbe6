//! Runs of consecutive frames where a per-frame flag holds: a foot's contacts, a stance.

use std::ops::Range;

/// The maximal runs of `true` in `flags`, in order, as frame ranges (end exclusive).
pub fn true_runs(flags: &[bool]) -> impl Iterator<Item = Range<usize>> + '_ {
    let mut t = 0;
    std::iter::from_fn(move || {
        while t < flags.len() && !flags[t] {
            t += 1;
        }
        let start = t;
        while t < flags.len() && flags[t] {
            t += 1;
        }
        (start < t).then_some(start..t)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_cover_every_true_frame_once() {
        let flags = [true, true, false, false, true, false, true, true, true];
        assert_eq!(true_runs(&flags).collect::<Vec<_>>(), vec![0..2, 4..5, 6..9]);
        assert_eq!(true_runs(&[false, false]).count(), 0);
        assert_eq!(true_runs(&[]).count(), 0);
    }
}

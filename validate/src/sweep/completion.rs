//! Whether a sweep (or a merge of shards) did the whole job: how many of
//! the cases it should hold finished, failed or are missing, and the
//! one-line summary the command prints when it did not.

use super::store::CaseRecord;

/// Most failures named in the one-line summary; the rest are counted.
const NAMED_FAILURES: usize = 3;
/// Longest error message quoted for one failure, in characters.
const ERROR_CHARS: usize = 160;

/// How complete a set of case records is.
#[derive(Debug, Clone, PartialEq)]
pub struct Completion {
    /// Cases the set should hold (a shard's, or the whole grid's).
    pub expected: usize,
    /// Of those, finished without error.
    pub done: usize,
    /// Of those, recorded with an error: (case number, message).
    pub failed: Vec<(usize, String)>,
    /// Of those, with no record at all.
    pub missing: usize,
}

impl Completion {
    /// The completion of `records` over the case numbers `expected`;
    /// records of other cases are ignored.
    pub fn of(expected: &[usize], records: &[CaseRecord]) -> Completion {
        let mut done = 0;
        let mut failed = Vec::new();
        let mut missing = 0;
        for &i in expected {
            match records.iter().find(|r| r.case.index == i) {
                None => missing += 1,
                Some(r) => match &r.error {
                    None => done += 1,
                    Some(e) => failed.push((i, e.clone())),
                },
            }
        }
        Completion {
            expected: expected.len(),
            done,
            failed,
            missing,
        }
    }

    /// Every expected case finished without error.
    pub fn is_whole(&self) -> bool {
        self.done == self.expected
    }

    /// `22 of 25 cases done, 3 failed: case 4 (…), case 9 (…), case 12 (…)`,
    /// on one line.
    pub fn summary_line(&self) -> String {
        let mut s = format!("{} of {} cases done", self.done, self.expected);
        if self.missing > 0 {
            s.push_str(&format!(", {} missing", self.missing));
        }
        if !self.failed.is_empty() {
            s.push_str(&format!(", {} failed: ", self.failed.len()));
            let named: Vec<String> = self
                .failed
                .iter()
                .take(NAMED_FAILURES)
                .map(|(i, e)| format!("case {i} ({})", one_line(e)))
                .collect();
            s.push_str(&named.join(", "));
            if self.failed.len() > NAMED_FAILURES {
                s.push_str(&format!(
                    ", and {} more (see sweep.csv)",
                    self.failed.len() - NAMED_FAILURES
                ));
            }
        }
        s
    }
}

/// An error message on one line, shortened to [`ERROR_CHARS`].
fn one_line(e: &str) -> String {
    let flat = e.split_whitespace().collect::<Vec<_>>().join(" ");
    if flat.chars().count() <= ERROR_CHARS {
        flat
    } else {
        flat.chars().take(ERROR_CHARS).collect::<String>() + "…"
    }
}

#[cfg(test)]
mod tests {
    use super::super::grid::Case;
    use super::*;

    fn rec(index: usize, error: Option<&str>) -> CaseRecord {
        CaseRecord {
            case: Case {
                index,
                values: vec![],
                seed: 0,
            },
            stats: None,
            error: error.map(String::from),
            elapsed_s: 0.0,
        }
    }

    #[test]
    fn a_whole_set_has_no_summary_to_complain_about() {
        let c = Completion::of(&[0, 1], &[rec(0, None), rec(1, None), rec(7, Some("x"))]);
        assert!(c.is_whole());
        assert_eq!(c.summary_line(), "2 of 2 cases done");
    }

    #[test]
    fn failures_and_missing_cases_are_counted_and_named() {
        let recs = [
            rec(0, None),
            rec(
                1,
                Some("disc.speed_rpm = -5 is out of range:\n allowed (0, 20000]"),
            ),
            rec(2, Some("b")),
            rec(4, Some("c")),
            rec(5, Some("d")),
        ];
        let c = Completion::of(&[0, 1, 2, 3, 4, 5], &recs);
        assert!(!c.is_whole());
        assert_eq!(
            c.summary_line(),
            "1 of 6 cases done, 1 missing, 4 failed: \
             case 1 (disc.speed_rpm = -5 is out of range: allowed (0, 20000]), \
             case 2 (b), case 4 (c), and 1 more (see sweep.csv)"
        );
    }

    #[test]
    fn long_messages_are_shortened() {
        let long = "x".repeat(500);
        let line = Completion::of(&[0], &[rec(0, Some(&long))]).summary_line();
        assert_eq!(
            line.chars().count(),
            "0 of 1 cases done, 1 failed: case 0 ()".len() + 161
        );
        assert!(line.ends_with("…)"));
    }
}

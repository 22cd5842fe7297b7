//! The natural order of names, shared by image folders, video chapters and station labels.

/// Natural order of names: runs of digits compare as numbers, so `f9` < `f10` and station
/// `9` < `10`; fewer leading zeros first on a tie (`f1` < `f01`); the rest byte by byte.
/// The one order of file names (image folders, chapters) and of labels (stations).
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    let (mut a, mut b) = (a.as_bytes(), b.as_bytes());
    loop {
        match (a.first(), b.first()) {
            (None, None) => return Ordering::Equal,
            (None, _) => return Ordering::Less,
            (_, None) => return Ordering::Greater,
            (Some(x), Some(y)) if x.is_ascii_digit() && y.is_ascii_digit() => {
                let da = a.iter().take_while(|c| c.is_ascii_digit()).count();
                let db = b.iter().take_while(|c| c.is_ascii_digit()).count();
                let (na, nb) = (&a[..da], &b[..db]);
                // Compare numerically without overflow: strip leading zeros, then length,
                // then digits; fewer leading zeros first on a tie ("1" < "01").
                let ta = &na[na.iter().take_while(|&&c| c == b'0').count()..];
                let tb = &nb[nb.iter().take_while(|&&c| c == b'0').count()..];
                let ord = ta
                    .len()
                    .cmp(&tb.len())
                    .then_with(|| ta.cmp(tb))
                    .then_with(|| da.cmp(&db));
                if ord != Ordering::Equal {
                    return ord;
                }
                a = &a[da..];
                b = &b[db..];
            }
            (Some(x), Some(y)) => {
                if x != y {
                    return x.cmp(y);
                }
                a = &a[1..];
                b = &b[1..];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_names_in_natural_order() {
        let mut v = vec![
            "f10.png", "f9.png", "f1.png", "a.png", "f01.png", "f100.png",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            ["a.png", "f1.png", "f01.png", "f9.png", "f10.png", "f100.png"]
        );
    }

    #[test]
    fn labels_in_natural_order() {
        let mut v = vec!["10", "b", "2", "a", "1", "desk 10", "desk 2"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["1", "2", "10", "a", "b", "desk 2", "desk 10"]);
    }
}

//! The core's errors for a wrong parameter count: one wording for every registered model,
//! however the count is given ("eucm: expected 2 parameters, got 3", issue #22).

use lensdist_core::{build, REGISTRY};

/// The wording's first words for `expected` parameters.
fn expected(name: &str, n: usize) -> String {
    let s = if n == 1 { "" } else { "s" };
    format!("{name}: expected {n} parameter{s}, got ")
}

#[test]
fn one_value_too_many_is_named_the_same_way_for_every_model() {
    for entry in REGISTRY {
        for ex in (entry.examples)() {
            let mut params = ex.params.clone();
            params.push(0.0);
            let err = match build(entry.name, ex.direction, &ex.layout, params) {
                Ok(_) => panic!("{}/{}: one value too many was accepted", entry.name, ex.label),
                Err(e) => e.0,
            };
            let want = format!("{}{}", expected(entry.name, ex.params.len()), ex.params.len() + 1);
            assert!(
                err.starts_with(&want),
                "{}/{}: {err:?} does not start with {want:?}",
                entry.name,
                ex.label
            );
        }
    }
}

#[test]
fn fixed_counts_refuse_other_counts_in_the_same_words() {
    let eucm = REGISTRY.iter().find(|e| e.name == "eucm").expect("eucm is registered");
    assert_eq!(
        (eucm.layout_for_count)(3).unwrap_err().0,
        "eucm: expected 2 parameters, got 3"
    );
    let fitz = REGISTRY
        .iter()
        .find(|e| e.name == "fitzgibbon")
        .expect("fitzgibbon is registered");
    assert_eq!(
        (fitz.layout_for_count)(2).unwrap_err().0,
        "fitzgibbon: expected 1 parameter, got 2"
    );
    // A model with a fixed set of parameters (one count in 0..=COUNTS has a layout; the
    // largest fixed set has 12): a layout that names another count is refused in the same
    // words as a count.
    const COUNTS: usize = 64;
    let mut fixed = 0;
    for entry in REGISTRY {
        let ex = &(entry.examples)()[0];
        let n = ex.params.len();
        let counts: Vec<usize> = (0..=COUNTS).filter(|&c| (entry.layout_for_count)(c).is_ok()).collect();
        if counts != [n] {
            continue;
        }
        fixed += 1;
        for key in ex.layout.0.keys() {
            let mut layout = ex.layout.clone();
            *layout.0.get_mut(key).expect("the key is in the layout") += 1;
            let err = build(entry.name, ex.direction, &layout, ex.params.clone())
                .err()
                .unwrap_or_else(|| panic!("{}: layout {key}+1 was accepted", entry.name));
            assert!(err.0.starts_with(&expected(entry.name, n)), "{}: {}", entry.name, err.0);
        }
    }
    // Ma's ten, Mallon's four, Lensfun's three, Fitzgibbon, EUCM, double sphere and
    // COLMAP's two thin-prism fisheyes.
    assert_eq!(fixed, 22);
}

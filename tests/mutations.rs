//! Property test: mutated versions of `models/ema.ema` (tokens deleted,
//! duplicated, swapped) never make the front end panic; each gives either a
//! model or diagnostics whose spans lie inside the source.

use proptest::prelude::*;

fn source() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/ema.ema")).unwrap()
}

mod common;

#[derive(Clone, Debug)]
enum Mutation {
    Delete(usize),
    Duplicate(usize),
    Swap(usize, usize),
}

/// The tokens (`common::tokens`: comments dropped, strings whole) mutated
/// and joined on one line.
fn apply(toks: &[String], muts: &[Mutation]) -> String {
    let mut pieces: Vec<String> = toks.to_vec();
    for m in muts {
        let n = pieces.len();
        if n == 0 {
            break;
        }
        match *m {
            Mutation::Delete(i) => {
                pieces.remove(i % n);
            }
            Mutation::Duplicate(i) => {
                let t = pieces[i % n].clone();
                pieces.insert(i % n, t);
            }
            Mutation::Swap(i, j) => pieces.swap(i % n, j % n),
        }
    }
    pieces.join(" ")
}

fn check_front_end(text: &str) {
    match fdic_grammar::parse(text) {
        Err(d) => assert!(
            d.span.start <= d.span.end && d.span.end <= text.len(),
            "bad span {:?}",
            d.span
        ),
        Ok(file) => {
            let components = fdic_compiler::lower::instanced_models(&file);
            for b in file
                .blocks
                .iter()
                .filter(|b| !components.contains(&b.name.name))
            {
                match fdic_compiler::lower(&file, &b.name.name) {
                    Ok(mut m) => {
                        // Linearization must also end in a result or a diagnostic.
                        if let Err(d) = fdic_compiler::linearize(&mut m, None) {
                            assert!(d.span.end <= text.len());
                        }
                    }
                    Err(ds) => {
                        assert!(!ds.is_empty());
                        for d in ds {
                            assert!(
                                d.span.start <= d.span.end && d.span.end <= text.len(),
                                "{}: bad span {:?}",
                                d.message,
                                d.span
                            );
                        }
                    }
                }
            }
        }
    }
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::Delete),
        any::<usize>().prop_map(Mutation::Duplicate),
        (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Mutation::Swap(i, j)),
    ]
}

proptest! {
    // A fixed seed: the same 10,000 mutated files on every run.
    #![proptest_config(ProptestConfig { cases: 10_000, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(0x00e4_a5eed), ..ProptestConfig::default() })]
    #[test]
    fn mutated_ema_never_panics(muts in proptest::collection::vec(mutation(), 1..4)) {
        let src = source();
        let toks = common::tokens(&src);
        let text = apply(&toks, &muts);
        check_front_end(&text);
    }
}

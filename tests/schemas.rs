//! Every `--format json` output and both bank files, on every shipped model,
//! validate against the JSON Schemas in `docs/schemas/` (written by
//! `scripts/gen_json_schemas.py`). The validator below implements the
//! subset of JSON Schema those files use: `type`, `properties`, `required`,
//! `additionalProperties: false`, `items`, `anyOf`, `enum`.

use serde_json::Value;

mod common;

fn schema(name: &str) -> Value {
    let path = format!(
        "{}/docs/schemas/{name}.schema.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn type_ok(t: &str, v: &Value) -> bool {
    match t {
        "null" => v.is_null(),
        "boolean" => v.is_boolean(),
        "integer" => v.is_i64() || v.is_u64(),
        "number" => v.is_number(),
        "string" => v.is_string(),
        "array" => v.is_array(),
        "object" => v.is_object(),
        _ => panic!("schema type `{t}` not supported"),
    }
}

/// The errors of `v` against `s`, with JSON paths.
fn validate(s: &Value, v: &Value, path: &str, errors: &mut Vec<String>) {
    if let Some(t) = s.get("type") {
        let ok = match t {
            Value::String(t) => type_ok(t, v),
            Value::Array(ts) => ts.iter().any(|t| type_ok(t.as_str().unwrap(), v)),
            _ => panic!("bad `type` in schema"),
        };
        if !ok {
            errors.push(format!("{path}: {v} is not of type {t}"));
            return;
        }
    }
    if let Some(e) = s.get("enum").and_then(Value::as_array) {
        if !e.contains(v) {
            errors.push(format!("{path}: {v} not in {e:?}"));
        }
    }
    if let Some(any) = s.get("anyOf").and_then(Value::as_array) {
        let ok = any.iter().any(|sub| {
            let mut e = Vec::new();
            validate(sub, v, path, &mut e);
            e.is_empty()
        });
        if !ok {
            errors.push(format!("{path}: {v} matches none of {any:?}"));
        }
    }
    if let (Some(props), Some(obj)) = (
        s.get("properties").and_then(Value::as_object),
        v.as_object(),
    ) {
        for r in s
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let r = r.as_str().unwrap();
            if !obj.contains_key(r) {
                errors.push(format!("{path}: missing `{r}`"));
            }
        }
        for (k, x) in obj {
            match props.get(k) {
                Some(sub) => validate(sub, x, &format!("{path}.{k}"), errors),
                None if s.get("additionalProperties") == Some(&Value::Bool(false)) => {
                    errors.push(format!("{path}: unexpected `{k}`"))
                }
                None => {}
            }
        }
    }
    if let (Some(items), Some(arr)) = (s.get("items"), v.as_array()) {
        for (i, x) in arr.iter().enumerate() {
            validate(items, x, &format!("{path}[{i}]"), errors);
        }
    }
}

fn assert_valid(name: &str, what: &str, v: &Value) {
    let mut errors = Vec::new();
    validate(&schema(name), v, "$", &mut errors);
    assert!(
        errors.is_empty(),
        "{what} against {name}.schema.json:\n{}",
        errors[..errors.len().min(10)].join("\n")
    );
}

fn json(args: &[&str]) -> Option<Value> {
    let (_, out, _) = common::run(args);
    (!out.trim().is_empty()).then(|| serde_json::from_str(&out).unwrap())
}

#[test]
fn every_json_output_matches_its_schema() {
    let mut files = vec!["models/ema.ema".to_string()];
    files.extend(common::example_files());
    let (mut n_lin, mut n_banks) = (0, 0);
    for f in &files {
        let c = json(&["check", f, "--format", "json"]).unwrap();
        assert_valid("check", f, &c);
        if let Some(a) = json(&["analyze", f, "--format", "json"]) {
            assert_valid("analysis", f, &a);
        }
        for m in c["models"].as_array().unwrap() {
            let name = m["name"].as_str().unwrap();
            if let Some(l) = json(&["linearize", f, "--model", name, "--format", "json"]) {
                assert_valid("linearization", &format!("{f} {name}"), &l);
                n_lin += 1;
                let s = json(&[
                    "linearize",
                    f,
                    "--model",
                    name,
                    "--format",
                    "json",
                    "--sparse",
                ])
                .unwrap();
                assert_valid("linearization-sparse", &format!("{f} {name} --sparse"), &s);
                assert_eq!(s["schema"], "fdic.linearization.sparse/1");
                // The triplets are the dense matrices' nonzeros.
                for m in ["E", "A", "B", "C", "D"] {
                    let dense = l["system"][m].as_array().unwrap();
                    let mut count = 0;
                    for (i, row) in dense.iter().enumerate() {
                        for (j, v) in row.as_array().unwrap().iter().enumerate() {
                            if v.as_f64() != Some(0.0) {
                                count += 1;
                                let found = s["system"][m]["entries"]
                                    .as_array()
                                    .unwrap()
                                    .iter()
                                    .any(|e| e[0] == i && e[1] == j && e[2] == *v);
                                assert!(found, "{f} {name} {m}[{i}][{j}]");
                            }
                        }
                    }
                    assert_eq!(s["system"][m]["entries"].as_array().unwrap().len(), count);
                }
            }
            if let Some(i) = json(&["inspect", f, "--model", name, "--format", "json"]) {
                assert_valid("inspection", &format!("{f} {name}"), &i);
            }
        }
        for s in c["fdi_specifications"].as_array().unwrap() {
            let spec = s["name"].as_str().unwrap();
            let dir =
                std::env::temp_dir().join(format!("fdic-schema-{}-{spec}", std::process::id()));
            let _ = common::run(&[
                "synthesize",
                f,
                "--spec",
                spec,
                "--out",
                dir.to_str().unwrap(),
            ]);
            for (file, schema_name) in [
                (format!("{spec}.json"), "synthesis"),
                (format!("{spec}.bank.json"), "bank"),
            ] {
                if let Ok(text) = std::fs::read_to_string(dir.join(&file)) {
                    assert_valid(schema_name, &file, &serde_json::from_str(&text).unwrap());
                    n_banks += 1;
                }
            }
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
    assert!(
        n_lin >= 15 && n_banks >= 30,
        "{n_lin} linearizations, {n_banks} bank files"
    );
}

#[test]
fn diagnostics_in_check_json_match_the_schema() {
    let dir = std::env::temp_dir().join(format!("fdic-schema-diag-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for code in fdic_grammar::Code::ALL {
        let e = fdic_grammar::explain::explain(code);
        let p = dir.join(format!("{}.ema", code.as_str()));
        std::fs::write(&p, &e.example).unwrap();
        let c = json(&["check", p.to_str().unwrap(), "--format", "json"]).unwrap();
        assert_valid("check", code.as_str(), &c);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_validator_rejects_what_it_should() {
    let s = schema("inspection");
    let mut v = json(&[
        "inspect",
        "models/ema.ema",
        "--model",
        "EmaRigid",
        "--format",
        "json",
    ])
    .unwrap();
    let mut e = Vec::new();
    validate(&s, &v, "$", &mut e);
    assert!(e.is_empty(), "{e:?}");
    v["inspection"]["order"] = Value::String("nine".into());
    v["surprise"] = Value::Bool(true);
    let mut e = Vec::new();
    validate(&s, &v, "$", &mut e);
    assert_eq!(e.len(), 2, "{e:?}");
}

//! The size rules of ARCHITECTURE.md, checked on every Rust source file of the workspace:
//! no file over [`MAX_FILE_CODE_LINES`] lines of code and no function over
//! [`MAX_FN_LINES`] lines, tests excluded (`tests/` folders, `tests.rs` files and
//! `#[cfg(test)]` modules). A line of code is a line with something on it besides
//! comments; a function's lines run from its `fn` to its closing brace, blank and
//! comment lines included. What breaks a rule is named with its size; [`ALLOWED`] lists
//! the files let off, and is empty.

use std::path::{Path, PathBuf};

/// Lines of code (comments, blank lines and tests aside) a source file may hold.
const MAX_FILE_CODE_LINES: usize = 800;

/// Lines a function may span, from `fn` to its closing brace.
const MAX_FN_LINES: usize = 120;

/// Files let off both rules, relative to the workspace root. Empty: a file that grows
/// past a rule is split by job, not added here.
const ALLOWED: &[&str] = &[];

/// The folders whose `.rs` files are checked (those that exist), relative to the root.
const SOURCE_DIRS: &[&str] = &[
    "src",
    "examples",
    "ingest/src",
    "api/src",
    "predict/src",
    "predict/examples",
    "cli/src",
    "bench/src",
];

/// The source with comments and the contents of string and character literals blanked
/// (newlines kept), so that braces and `fn` are found only where they are code.
fn code_only(src: &str) -> String {
    let b = src.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let blank = |out: &mut Vec<u8>, s: &[u8]| {
        out.extend(s.iter().map(|&c| if c == b'\n' { b'\n' } else { b' ' }))
    };
    let mut i = 0;
    while i < b.len() {
        let rest = &b[i..];
        let ident_before = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if rest.starts_with(b"//") {
            let end = rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
            blank(&mut out, &rest[..end]);
            i += end;
        } else if rest.starts_with(b"/*") {
            // Block comments nest in Rust.
            let (mut depth, mut j) = (0usize, 0usize);
            while j < rest.len() {
                if rest[j..].starts_with(b"/*") {
                    depth += 1;
                    j += 2;
                } else if rest[j..].starts_with(b"*/") {
                    depth -= 1;
                    j += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    j += 1;
                }
            }
            blank(&mut out, &rest[..j]);
            i += j;
        } else if !ident_before && raw_string_len(rest).is_some() {
            let n = raw_string_len(rest).unwrap();
            out.extend_from_slice(b"\"\"");
            blank(&mut out, &rest[2..n]);
            i += n;
        } else if rest[0] == b'"' {
            let mut j = 1;
            while j < rest.len() && rest[j] != b'"' {
                j += if rest[j] == b'\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(rest.len());
            out.push(b'"');
            blank(&mut out, &rest[1..end - 1]);
            out.push(b'"');
            i += end;
        } else if rest[0] == b'\'' {
            // A character literal ('x', '\n', '\u{1F600}', '{'), not a lifetime ('a).
            match char_literal_len(rest) {
                Some(n) => {
                    blank(&mut out, &rest[..n]);
                    i += n;
                }
                None => {
                    out.push(b'\'');
                    i += 1;
                }
            }
        } else {
            out.push(rest[0]);
            i += 1;
        }
    }
    String::from_utf8(out).expect("blanking keeps UTF-8 (only ASCII is written)")
}

/// The length of a raw string literal (`r"…"`, `r#"…"#`, `br"…"`) starting at `s`.
fn raw_string_len(s: &[u8]) -> Option<usize> {
    let start = if s.starts_with(b"br") {
        2
    } else if s.starts_with(b"r") {
        1
    } else {
        return None;
    };
    let hashes = s[start..].iter().take_while(|&&c| c == b'#').count();
    if s.get(start + hashes) != Some(&b'"') {
        return None;
    }
    let body = start + hashes + 1;
    let mut close = vec![b'"'];
    close.extend(std::iter::repeat_n(b'#', hashes));
    (body..s.len())
        .find(|&j| s[j..].starts_with(&close))
        .map(|j| j + close.len())
}

/// The length of a character literal starting at `s` (which starts with `'`).
fn char_literal_len(s: &[u8]) -> Option<usize> {
    if s.get(1) == Some(&b'\\') {
        // The escaped character itself may be a quote ('\'').
        let close = s.get(3..)?.iter().take(10).position(|&c| c == b'\'')?;
        return Some(close + 4);
    }
    // One character of up to four UTF-8 bytes, then the closing quote.
    let ch = std::str::from_utf8(&s[1..s.len().min(5)])
        .or_else(|e| std::str::from_utf8(&s[1..1 + e.valid_up_to()]))
        .ok()?
        .chars()
        .next()?;
    let n = 1 + ch.len_utf8();
    (s.get(n) == Some(&b'\'')).then_some(n + 1)
}

/// The index of the brace that closes the one at `open` in `code`.
fn closing_brace(code: &[u8], open: usize) -> usize {
    let mut depth = 0usize;
    for (j, &c) in code.iter().enumerate().skip(open) {
        match c {
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return j;
                }
            }
            _ => {}
        }
    }
    code.len() - 1
}

/// The 0-based line of byte `at`.
fn line_of(code: &[u8], at: usize) -> usize {
    code[..at].iter().filter(|&&c| c == b'\n').count()
}

/// The lines (0-based, inclusive ranges) of the `#[cfg(test)]` items of `code`.
fn test_ranges(code: &str) -> Vec<(usize, usize)> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("#[cfg(test)]") {
        let at = from + k;
        from = at + 1;
        // The item the attribute is on: up to its body's brace, or a `;` (a `mod x;`).
        let Some(end) = code[at..].find(['{', ';']).map(|e| at + e) else {
            continue;
        };
        let last = if b[end] == b'{' {
            closing_brace(b, end)
        } else {
            end
        };
        out.push((line_of(b, at), line_of(b, last)));
    }
    out
}

/// What one file measures: its lines of code, and each function over the limit as
/// (name, first line 1-based, lines).
struct Measure {
    code_lines: usize,
    long_fns: Vec<(String, usize, usize)>,
}

fn measure(src: &str) -> Measure {
    let code = code_only(src);
    let tests = test_ranges(&code);
    let in_tests = |line: usize| tests.iter().any(|&(a, b)| (a..=b).contains(&line));
    let code_lines = code
        .lines()
        .enumerate()
        .filter(|(i, l)| !l.trim().is_empty() && !in_tests(*i))
        .count();
    let b = code.as_bytes();
    let mut long_fns = Vec::new();
    let mut from = 0;
    while let Some(k) = code[from..].find("fn ") {
        let at = from + k;
        from = at + 3;
        let word_start = at == 0 || !(b[at - 1].is_ascii_alphanumeric() || b[at - 1] == b'_');
        if !word_start || in_tests(line_of(b, at)) {
            continue;
        }
        let name: String = code[at + 3..]
            .trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        // A declaration without a body (in a trait, or a fn pointer type) ends at `;`
        // or `)` before any `{`.
        let Some(open) = code[at..].find(['{', ';']).map(|e| at + e) else {
            continue;
        };
        if b[open] != b'{' || name.is_empty() {
            continue;
        }
        let (first, last) = (line_of(b, at), line_of(b, closing_brace(b, open)));
        let lines = last - first + 1;
        if lines > MAX_FN_LINES {
            long_fns.push((name, first + 1, lines));
        }
    }
    Measure {
        code_lines,
        long_fns,
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries {
        let p = e.expect("a readable folder entry").path();
        if p.is_dir() {
            if !p.ends_with("tests") {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") && !p.ends_with("tests.rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_source_file_or_function_is_too_long_to_read_in_one_sitting() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in SOURCE_DIRS {
        rust_files(&root.join(dir), &mut files);
    }
    for build in [
        "build.rs",
        "ingest/build.rs",
        "api/build.rs",
        "predict/build.rs",
    ] {
        if root.join(build).is_file() {
            files.push(root.join(build));
        }
    }
    assert!(files.len() > 50, "found only {} source files", files.len());
    let mut broken = Vec::new();
    for path in &files {
        let rel = path.strip_prefix(root).unwrap().display().to_string();
        let m = measure(&std::fs::read_to_string(path).unwrap());
        if ALLOWED.contains(&rel.as_str()) {
            continue;
        }
        if m.code_lines > MAX_FILE_CODE_LINES {
            broken.push(format!("{rel}: {} lines of code", m.code_lines));
        }
        for (name, line, n) in m.long_fns {
            broken.push(format!("{rel}:{line}: fn {name} spans {n} lines"));
        }
    }
    assert!(
        broken.is_empty(),
        "over {MAX_FILE_CODE_LINES} lines of code per file or {MAX_FN_LINES} lines per function \
         (split by job):\n{}",
        broken.join("\n")
    );
}

#[test]
fn the_allow_list_names_only_files_that_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for f in ALLOWED {
        assert!(root.join(f).is_file(), "{f} is allowed but does not exist");
    }
}

#[test]
fn comments_strings_and_tests_are_not_code() {
    let src = r####"//! A module.
/* a block { with a brace
   /* nested */ still a comment fn nope() { */
const S: &str = "fn not_a_fn() { {";
const R: &str = r#"fn raw() { "#;
const C: [char; 2] = ['{', '\''];
fn real<'a>(x: &'a str) -> &'a str {
    // fn inside() {
    x
}

#[cfg(test)]
mod tests {
    fn helper() {}
}
"####;
    let m = measure(src);
    // Code lines: the three consts and fn real's three (its comment line aside).
    assert_eq!(m.code_lines, 6, "{}", code_only(src));
    assert!(m.long_fns.is_empty());
}

#[test]
fn a_long_function_is_found_with_its_line_and_span() {
    let body = "    let x = 1;\n".repeat(MAX_FN_LINES);
    let src = format!(
        "//! m\n\nfn short() {{}}\n\npub(crate) fn long_one(a: u8) -> u8 {{\n{body}    a\n}}\n"
    );
    let m = measure(&src);
    assert_eq!(
        m.long_fns,
        vec![("long_one".to_string(), 5, MAX_FN_LINES + 3)]
    );
    assert_eq!(m.code_lines, 3 + MAX_FN_LINES + 1);
    // Inside #[cfg(test)] it does not count.
    let in_test = format!("//! m\n#[cfg(test)]\nmod tests {{\n{src}}}\n");
    assert!(measure(&in_test).long_fns.is_empty());
}

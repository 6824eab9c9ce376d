//! YAML (1.2 core schema) into a tree whose every key and value keeps its line:column, built
//! from saphyr-parser's events, so that spec errors can point at the exact place.

use saphyr_parser::{Event, Parser, ScalarStyle, Span};

/// A place in the file: 1-based line and column.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Mark {
    pub line: usize,
    pub column: usize,
}

impl Mark {
    fn of(span: &Span) -> Mark {
        Mark { line: span.start.line(), column: span.start.col() + 1 }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Null,
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Seq(Vec<Node>),
    Map(Vec<(Key, Node)>),
}

/// A mapping key (always a scalar in a spec) and where it stands.
#[derive(Clone, Debug, PartialEq)]
pub struct Key {
    pub name: String,
    pub mark: Mark,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub value: Value,
    pub mark: Mark,
}

impl Node {
    /// "got ..." text for error messages.
    pub fn describe(&self) -> String {
        match &self.value {
            Value::Null => "null".into(),
            Value::Bool(b) => format!("boolean {b}"),
            Value::Int(i) => format!("integer {i}"),
            Value::Float(f) => format!("number {f}"),
            Value::Str(s) => format!("string {s:?}"),
            Value::Seq(v) => format!("a list of {}", v.len()),
            Value::Map(_) => "a mapping".into(),
        }
    }

    pub fn get(&self, key: &str) -> Option<&Node> {
        match &self.value {
            Value::Map(m) => m.iter().find(|(k, _)| k.name == key).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The node at a dotted path (`network.hidden`), as far as it exists: the deepest node
    /// found and whether the whole path was found.
    pub fn locate(&self, path: &str) -> (&Node, bool) {
        let mut n = self;
        for part in path.split('.').filter(|p| !p.is_empty()) {
            match n.get(part) {
                Some(c) => n = c,
                None => return (n, false),
            }
        }
        (n, true)
    }

    /// The value as JSON (for merging into serde-typed configs).
    pub fn to_json(&self) -> Result<serde_json::Value, String> {
        Ok(match &self.value {
            Value::Null => serde_json::Value::Null,
            Value::Bool(b) => (*b).into(),
            Value::Int(i) => (*i).into(),
            Value::Float(f) => serde_json::Number::from_f64(*f).map(serde_json::Value::Number).ok_or_else(|| format!("expected a finite number (got {f})"))?,
            Value::Str(s) => s.clone().into(),
            Value::Seq(v) => serde_json::Value::Array(v.iter().map(Node::to_json).collect::<Result<_, _>>()?),
            Value::Map(m) => serde_json::Value::Object(m.iter().map(|(k, v)| Ok((k.name.clone(), v.to_json()?))).collect::<Result<_, String>>()?),
        })
    }
}

/// A syntax error: where and what.
#[derive(Clone, Debug, PartialEq)]
pub struct SyntaxError {
    pub mark: Mark,
    pub message: String,
}

/// The plain scalar `s` under the YAML 1.2 core schema (plus `_` digit separators in numbers).
fn resolve_plain(s: &str) -> Value {
    match s {
        "" | "~" | "null" | "Null" | "NULL" => return Value::Null,
        "true" | "True" | "TRUE" => return Value::Bool(true),
        "false" | "False" | "FALSE" => return Value::Bool(false),
        ".inf" | ".Inf" | ".INF" | "+.inf" | "+.Inf" | "+.INF" => return Value::Float(f64::INFINITY),
        "-.inf" | "-.Inf" | "-.INF" => return Value::Float(f64::NEG_INFINITY),
        ".nan" | ".NaN" | ".NAN" => return Value::Float(f64::NAN),
        _ => {}
    }
    let t = s.replace('_', "");
    let digits = |x: &str, radix: u32| !x.is_empty() && x.chars().all(|c| c.is_digit(radix));
    let (sign, body) = match t.strip_prefix('-') {
        Some(b) => (-1i128, b),
        None => (1, t.strip_prefix('+').unwrap_or(&t)),
    };
    let int = if let Some(h) = body.strip_prefix("0x") {
        digits(h, 16).then(|| i128::from_str_radix(h, 16).ok()).flatten()
    } else if let Some(o) = body.strip_prefix("0o") {
        digits(o, 8).then(|| i128::from_str_radix(o, 8).ok()).flatten()
    } else {
        digits(body, 10).then(|| body.parse::<i128>().ok()).flatten()
    };
    if let Some(i) = int.and_then(|i| i64::try_from(sign * i).ok()) {
        return Value::Int(i);
    }
    let looks_numeric = !body.is_empty()
        && body.chars().all(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '+' | '-'))
        && body.chars().next().is_some_and(|c| c.is_ascii_digit() || c == '.');
    if looks_numeric {
        if let Ok(f) = t.parse::<f64>() {
            return Value::Float(f);
        }
    }
    Value::Str(s.to_string())
}

enum Frame {
    Seq(Vec<Node>, Mark, usize),
    Map(Vec<(Key, Node)>, Mark, usize, Option<Key>),
}

/// Parses one YAML document. `Ok(None)`: the file holds no document (empty or comments only).
pub fn parse(text: &str) -> Result<Option<Node>, SyntaxError> {
    let mut stack: Vec<Frame> = Vec::new();
    let mut anchors: std::collections::HashMap<usize, Node> = Default::default();
    let mut root: Option<Node> = None;
    let mut documents = 0;
    for ev in Parser::new_from_str(text) {
        let (event, span) = ev.map_err(|e| SyntaxError { mark: Mark { line: e.marker().line(), column: e.marker().col() + 1 }, message: e.info().to_string() })?;
        let mark = Mark::of(&span);
        let node = match event {
            Event::DocumentStart(_) => {
                documents += 1;
                if documents > 1 {
                    return Err(SyntaxError { mark, message: "a job spec is one YAML document (found a second `---`)".into() });
                }
                continue;
            }
            Event::StreamStart | Event::StreamEnd | Event::DocumentEnd | Event::Nothing => continue,
            Event::Alias(id) => match anchors.get(&id) {
                Some(n) => Node { value: n.value.clone(), mark },
                None => return Err(SyntaxError { mark, message: "alias of an unknown anchor".into() }),
            },
            Event::Scalar(s, style, anchor, _tag) => {
                let value = if matches!(style, ScalarStyle::Plain) { resolve_plain(&s) } else { Value::Str(s.into_owned()) };
                let n = Node { value, mark };
                if anchor > 0 {
                    anchors.insert(anchor, n.clone());
                }
                n
            }
            Event::SequenceStart(anchor, _) => {
                stack.push(Frame::Seq(Vec::new(), mark, anchor));
                continue;
            }
            Event::MappingStart(anchor, _) => {
                stack.push(Frame::Map(Vec::new(), mark, anchor, None));
                continue;
            }
            Event::SequenceEnd => match stack.pop() {
                Some(Frame::Seq(items, m, anchor)) => {
                    let n = Node { value: Value::Seq(items), mark: m };
                    if anchor > 0 {
                        anchors.insert(anchor, n.clone());
                    }
                    n
                }
                _ => return Err(SyntaxError { mark, message: "unbalanced sequence".into() }),
            },
            Event::MappingEnd => match stack.pop() {
                Some(Frame::Map(items, m, anchor, _)) => {
                    let n = Node { value: Value::Map(items), mark: m };
                    if anchor > 0 {
                        anchors.insert(anchor, n.clone());
                    }
                    n
                }
                _ => return Err(SyntaxError { mark, message: "unbalanced mapping".into() }),
            },
        };
        match stack.last_mut() {
            None => root = Some(node),
            Some(Frame::Seq(items, _, _)) => items.push(node),
            Some(Frame::Map(items, _, _, pending)) => match pending.take() {
                None => {
                    let name = match node.value {
                        Value::Str(s) => s,
                        Value::Int(i) => i.to_string(),
                        Value::Bool(b) => b.to_string(),
                        Value::Float(f) => f.to_string(),
                        Value::Null => "null".into(),
                        Value::Seq(_) | Value::Map(_) => return Err(SyntaxError { mark: node.mark, message: "a mapping key must be a plain name, not a list or mapping".into() }),
                    };
                    if let Some((k, _)) = items.iter().find(|(k, _)| k.name == name) {
                        return Err(SyntaxError {
                            mark: node.mark,
                            message: format!("duplicate key `{name}` (first at line {} column {})", k.mark.line, k.mark.column),
                        });
                    }
                    *pending = Some(Key { name, mark: node.mark });
                }
                Some(key) => items.push((key, node)),
            },
        }
    }
    Ok(root)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalars_resolve_and_marks_are_one_based() {
        let n = parse("a: 1\nb: [2.5, x, 'y', null, true, 1_000, -0x10]\nc:\n  d: .inf\n").unwrap().unwrap();
        assert_eq!(n.get("a").unwrap().value, Value::Int(1));
        assert_eq!(n.get("a").unwrap().mark, Mark { line: 1, column: 4 });
        let Value::Seq(b) = &n.get("b").unwrap().value else { panic!() };
        assert_eq!(b[0].value, Value::Float(2.5));
        assert_eq!(b[1].value, Value::Str("x".into()));
        assert_eq!(b[2].value, Value::Str("y".into()));
        assert_eq!(b[3].value, Value::Null);
        assert_eq!(b[4].value, Value::Bool(true));
        assert_eq!(b[5].value, Value::Int(1000));
        assert_eq!(b[6].value, Value::Int(-16));
        assert_eq!(n.locate("c.d").0.mark, Mark { line: 4, column: 6 });
        assert!(parse("a: 1\na: 2\n").unwrap_err().message.contains("duplicate key `a`"));
        assert!(parse("").unwrap().is_none());
        assert!(parse("a: [1\n").is_err());
    }
}

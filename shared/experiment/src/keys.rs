//! What an experiment file's keys are: the line each stands on, whether the schema knows it
//! (and, when it does not, the nearest key it does), and whether its value has the right type,
//! said in plain words. `Config::parse` asks these before serde does, so that an error names
//! the line and the key; serde's own message is the last resort.

use std::collections::BTreeMap;

/// The line (from 1) of every key of a TOML text, by dotted path (`strategy.population`,
/// `events[0].at`).
#[derive(Debug, Default)]
pub struct KeyLines(BTreeMap<String, usize>);

impl KeyLines {
    /// The keys of `text`; none when it does not parse (the parse error says where).
    pub fn of(text: &str) -> Self {
        let mut lines = BTreeMap::new();
        if let Ok(table) = toml::de::DeTable::parse(text) {
            let line = |at: usize| text[..at.min(text.len())].matches('\n').count() + 1;
            walk(table.get_ref(), "", &line, &mut lines);
        }
        KeyLines(lines)
    }

    /// The line of a key, or of the nearest enclosing key the text has: `strategy.population`
    /// falls back to the `[strategy]` header, `world_model.hidden[1]` to `world_model.hidden`.
    pub fn line(&self, path: &str) -> Option<usize> {
        let mut p = path;
        loop {
            if let Some(l) = self.0.get(p) {
                return Some(*l);
            }
            p = &p[..p.rfind(['.', '['])?];
        }
    }

    /// The line of the first key named `name` (the last part of its path), for a message
    /// that names a key but not its table.
    pub fn line_of_name(&self, name: &str) -> Option<usize> {
        self.0.iter().filter(|(p, _)| p.rsplit(['.', ']']).next() == Some(name)).map(|(_, l)| *l).min()
    }
}

fn walk(table: &toml::de::DeTable<'_>, prefix: &str, line: &dyn Fn(usize) -> usize, out: &mut BTreeMap<String, usize>) {
    for (k, v) in table {
        let path = if prefix.is_empty() { k.get_ref().to_string() } else { format!("{prefix}.{}", k.get_ref()) };
        out.entry(path.clone()).or_insert_with(|| line(k.span().start));
        match v.get_ref() {
            toml::de::DeValue::Table(t) => walk(t, &path, line, out),
            toml::de::DeValue::Array(a) => {
                for (i, e) in a.iter().enumerate() {
                    if let toml::de::DeValue::Table(t) = e.get_ref() {
                        walk(t, &format!("{path}[{i}]"), line, out);
                    }
                }
            }
            _ => {}
        }
    }
}

/// The dotted path of the first key of `table` that is named `word`, or whose string value is
/// `word`: what a message of serde's (which quotes one of the two) is about.
pub fn path_of(table: &toml::Table, word: &str, prefix: &str) -> Option<String> {
    for (k, v) in table {
        let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        let found = match v {
            toml::Value::Table(t) => path_of(t, word, &path),
            toml::Value::Array(a) => a.iter().enumerate().find_map(|(i, e)| match e {
                toml::Value::Table(t) => path_of(t, word, &format!("{path}[{i}]")),
                toml::Value::String(s) if s == word => Some(format!("{path}[{i}]")),
                _ => None,
            }),
            toml::Value::String(s) if s == word => Some(path.clone()),
            _ => None,
        };
        if found.is_some() {
            return found;
        }
        if k == word {
            return Some(path);
        }
    }
    None
}

/// A key of the file that the schema does not have, or a value of the wrong type.
#[derive(Debug, PartialEq)]
pub struct KeyProblem {
    /// The key's dotted path.
    pub path: String,
    /// The value as written, empty for an unknown key.
    pub value: String,
    /// What is wrong and what would be right, e.g. "no such key; did you mean `population`?".
    pub says: String,
}

/// Tables whose keys are names the user chooses (roles, hosts), not the schema's.
const FREE: [&str; 3] = ["supervision.roles", "hosts", "placement"];

/// Checks `user`'s keys against `schema` (the serialised config the file is read over): the
/// first key that the schema does not know, or whose value has the wrong type.
pub fn check(user: &toml::Table, schema: &toml::Table, prefix: &str) -> Result<(), KeyProblem> {
    for (k, v) in user {
        let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        let Some(expected) = schema.get(k) else {
            // A key the serialised default omits (optional, or an empty collection serde
            // skips) is still one of the reference's (`crate::options`).
            let reference = crate::options::names_under(prefix);
            if reference.contains(&k.as_str()) || FREE.contains(&prefix) {
                continue;
            }
            let mut known: Vec<&str> = schema.keys().map(String::as_str).collect();
            known.extend(reference);
            known.sort_unstable();
            known.dedup();
            let says = match nearest(k, &known) {
                Some(n) => format!("no such key; did you mean `{n}`?"),
                None => format!(
                    "no such key{}; the keys here are {} (`orchestrator options` lists them all)",
                    if prefix.is_empty() { String::new() } else { format!(" in [{prefix}]") },
                    known.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")
                ),
            };
            return Err(KeyProblem { path, value: String::new(), says });
        };
        let wrong = |says: &str| Err(KeyProblem { path: path.clone(), value: v.to_string(), says: says.into() });
        match (expected, v) {
            (toml::Value::Table(s), toml::Value::Table(u)) if !FREE.contains(&path.as_str()) => check(u, s, &path)?,
            (toml::Value::Table(_), toml::Value::Table(_)) => {}
            (toml::Value::Table(_), _) => return wrong("a table of keys, e.g. `[section]` lines"),
            (toml::Value::Integer(_), toml::Value::Integer(n)) if *n < 0 => return wrong("a whole number ≥ 0"),
            (toml::Value::Integer(_), toml::Value::Integer(_)) => {}
            (toml::Value::Integer(_), _) => return wrong("a whole number (e.g. 3, without a decimal point)"),
            (toml::Value::Float(_), toml::Value::Float(_) | toml::Value::Integer(_)) => {}
            (toml::Value::Float(_), _) => return wrong("a number (e.g. 0.5)"),
            (toml::Value::Boolean(_), toml::Value::Boolean(_)) => {}
            (toml::Value::Boolean(_), _) => return wrong("true or false"),
            (toml::Value::String(_), toml::Value::String(_)) => {}
            (toml::Value::String(_), _) => {
                return wrong("a string in quotes (`orchestrator options` lists the choices)")
            }
            (toml::Value::Array(_), toml::Value::Array(_)) => {}
            (toml::Value::Array(_), _) => return wrong("a list in brackets, e.g. [4, 4]"),
            _ => {}
        }
    }
    Ok(())
}

/// The known key nearest to `key` by edit distance, if it is near enough to be a typo.
pub fn nearest<'a>(key: &str, known: &[&'a str]) -> Option<&'a str> {
    let limit = (key.chars().count() / 3).max(2);
    known.iter().map(|k| (distance(key, k), *k)).filter(|(d, _)| *d <= limit).min().map(|(_, k)| k)
}

/// Levenshtein distance, with a swap of two neighbouring letters counted as one edit.
fn distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
    for (i, row) in d.iter_mut().enumerate() {
        row[0] = i;
    }
    for (j, cell) in d[0].iter_mut().enumerate() {
        *cell = j;
    }
    for i in 1..=a.len() {
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            d[i][j] = (d[i - 1][j] + 1).min(d[i][j - 1] + 1).min(d[i - 1][j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d[i][j] = d[i][j].min(d[i - 2][j - 2] + 1);
            }
        }
    }
    d[a.len()][b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_know_their_lines_and_fall_back_to_their_table() {
        let text = "seed = 1\n\n[strategy]\npopulation = 60\n[[events]]\nat = 3\n";
        let l = KeyLines::of(text);
        assert_eq!(
            (l.line("seed"), l.line("strategy.population"), l.line("events[0].at")),
            (Some(1), Some(4), Some(6))
        );
        assert_eq!(l.line("strategy.mutation"), Some(3), "an absent key is placed at its table");
        assert_eq!(l.line("gait.lift"), None);
        assert_eq!(l.line_of_name("at"), Some(6));
    }

    #[test]
    fn a_typo_is_told_its_nearest_key() {
        assert_eq!(nearest("popluation", &["population", "crossover"]), Some("population"));
        assert_eq!(nearest("populatoin", &["population"]), Some("population"));
        assert_eq!(nearest("colour", &["population", "crossover"]), None);
    }
}

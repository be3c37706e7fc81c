//! The reading helpers the element parsers share: a [`Ctx`] that collects positioned
//! diagnostics while attributes and child elements are read from a roxmltree document.

use super::diagnostic::Diagnostic;
use super::model::Vrf;
use roxmltree::{Attribute, Document, Node};

/// Parses `text` as XML, or returns the positioned "malformed XML" error.
pub(crate) fn parse_document<'i>(file: &str, text: &'i str) -> Result<Document<'i>, Diagnostic> {
    Document::parse(text).map_err(|e| {
        let pos = e.pos();
        let message = e.to_string();
        let message = message
            .strip_suffix(&format!(" at {pos}"))
            .unwrap_or(&message)
            .to_string();
        Diagnostic::error(file, pos.row, pos.col, format!("malformed XML: {message}"))
    })
}

/// A value range an attribute must lie in.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Range {
    Any,
    Positive,
    NonNegative,
    /// Closed interval.
    Within(f32, f32),
}

impl Range {
    fn admits(self, v: f32) -> bool {
        match self {
            Range::Any => true,
            Range::Positive => v > 0.0,
            Range::NonNegative => v >= 0.0,
            Range::Within(lo, hi) => (lo..=hi).contains(&v),
        }
    }

    fn describe(self) -> String {
        match self {
            Range::Any => "finite".to_string(),
            Range::Positive => "> 0".to_string(),
            Range::NonNegative => ">= 0".to_string(),
            Range::Within(lo, hi) => format!("in [{lo}, {hi}]"),
        }
    }
}

/// An optional attribute read: absent, present but wrong (already reported), or a value.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Got<T> {
    Absent,
    Bad,
    Value(T),
}

impl<T> Got<T> {
    /// The value, or `default` when absent; `None` when it was wrong.
    pub fn or(self, default: T) -> Option<T> {
        self.or_else(|| Some(default))
    }

    /// The value, or `default()` when absent; `None` when it was wrong.
    pub fn or_else(self, default: impl FnOnce() -> Option<T>) -> Option<T> {
        match self {
            Got::Absent => default(),
            Got::Bad => None,
            Got::Value(v) => Some(v),
        }
    }

    pub fn is_present(&self) -> bool {
        !matches!(self, Got::Absent)
    }
}

/// A value quoted in a message, cut short if long.
pub(crate) fn shown(s: &str) -> String {
    const MAX: usize = 40;
    let s = s.trim();
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        let cut: String = s.chars().take(MAX).collect();
        format!("{cut}...")
    }
}

/// Parses one number; NaN and infinities are rejected. The error says what is wrong.
pub(crate) fn parse_number(s: &str) -> Result<f32, String> {
    let t = s.trim();
    if t.is_empty() {
        return Err("the value is empty; expected a number".to_string());
    }
    match t.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{}` is not a finite number", shown(t))),
        Err(_) => Err(format!("`{}` is not a number", shown(t))),
    }
}

/// The whitespace-separated tokens of `s`, with their byte offsets in `s`.
pub(crate) fn tokens(s: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for (i, c) in s.char_indices() {
        match (c.is_whitespace(), start) {
            (true, Some(b)) => {
                out.push((b, &s[b..i]));
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    if let Some(b) = start {
        out.push((b, &s[b..]));
    }
    out
}

/// The edit distance between two short names (for "did you mean" hints).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != *cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

/// The known name `name` is probably a misspelling of: equal but for case, or at most two
/// edits away.
pub(crate) fn suggestion<'k>(name: &str, known: &[&'k str]) -> Option<&'k str> {
    if name.chars().count() > 64 {
        return None;
    }
    known
        .iter()
        .find(|k| k.eq_ignore_ascii_case(name))
        .or_else(|| {
            known
                .iter()
                .map(|k| {
                    (
                        edit_distance(&name.to_ascii_lowercase(), &k.to_ascii_lowercase()),
                        k,
                    )
                })
                .filter(|(d, k)| *d <= 2 && *d < k.len() / 2)
                .min_by_key(|(d, _)| *d)
                .map(|(_, k)| k)
        })
        .copied()
}

/// The name of an element as messages show it: `<Engine>`.
pub(crate) fn tag(node: Node) -> String {
    format!("<{}>", node.tag_name().name())
}

/// The attributes a `<Blueprint>` element may carry (of any kind).
pub(crate) const BLUEPRINT_ATTRS: &[&str] = &["id", "type", "name"];

/// What a blueprint file describes, told by its `<Blueprint>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `<Blueprint type="assembly">`.
    Assembly,
    /// A `<Blueprint>` holding a `<MyFirstCar>`.
    Car,
    /// A `<Blueprint>` holding a `<Wheel>` and a `<Tyre>`.
    Wheel,
    /// None of these.
    Unknown,
}

impl Kind {
    pub fn describe(self) -> &'static str {
        match self {
            Kind::Assembly => "an assembly blueprint",
            Kind::Car => "a car blueprint",
            Kind::Wheel => "a wheel blueprint",
            Kind::Unknown => "not a blueprint this loader knows",
        }
    }
}

/// The first `<Blueprint>` child of the root element, whatever the root is called.
fn first_blueprint<'a, 'i>(doc: &'a Document<'i>) -> Option<Node<'a, 'i>> {
    doc.root_element()
        .children()
        .find(|n| n.is_element() && n.tag_name().name() == "Blueprint")
}

/// Tells the kind of a parsed blueprint document.
pub(crate) fn kind_of(doc: &Document) -> Kind {
    let Some(bp) = first_blueprint(doc) else {
        return Kind::Unknown;
    };
    if bp.attribute("type") == Some("assembly") {
        return Kind::Assembly;
    }
    let has = |name: &str| {
        bp.children()
            .any(|n| n.is_element() && n.tag_name().name() == name)
    };
    if has("MyFirstCar") {
        Kind::Car
    } else if has("Wheel") && has("Tyre") {
        Kind::Wheel
    } else {
        Kind::Unknown
    }
}

/// Collects the diagnostics of one file while its document is read.
pub(crate) struct Ctx<'a, 'i> {
    pub file: &'a str,
    pub doc: &'a Document<'i>,
    pub diags: Vec<Diagnostic>,
}

impl<'a, 'i> Ctx<'a, 'i> {
    pub fn new(file: &'a str, doc: &'a Document<'i>) -> Self {
        Self {
            file,
            doc,
            diags: Vec::new(),
        }
    }

    /// 1-based line and column of a byte offset in the document.
    pub fn line_col(&self, byte: usize) -> (u32, u32) {
        let text = self.doc.input_text();
        let mut b = byte.min(text.len());
        while !text.is_char_boundary(b) {
            b -= 1;
        }
        let p = self.doc.text_pos_at(b);
        (p.row, p.col)
    }

    pub fn error_at(&mut self, byte: usize, message: impl Into<String>) {
        let (line, col) = self.line_col(byte);
        self.diags
            .push(Diagnostic::error(self.file, line, col, message));
    }

    pub fn warning_at(&mut self, byte: usize, message: impl Into<String>) {
        let (line, col) = self.line_col(byte);
        self.diags
            .push(Diagnostic::warning(self.file, line, col, message));
    }

    /// The start (`<`) of an element.
    pub fn at_node(node: Node) -> usize {
        node.range().start
    }

    /// The start of an attribute's value (just inside the quote).
    pub fn at_value(attr: &Attribute) -> usize {
        attr.range_value().start
    }

    /// The byte in the document of offset `offset` inside the (decoded) value of `attr`; the
    /// start of the value when the raw text differs from the decoded value (entities).
    pub fn at_value_offset(&self, attr: &Attribute, offset: usize) -> usize {
        let range = attr.range_value();
        // XML turns tabs and line breaks in values into spaces; entities change lengths.
        let same_layout = |raw: &str, value: &str| {
            raw.len() == value.len()
                && raw
                    .bytes()
                    .zip(value.bytes())
                    .all(|(r, v)| r == v || (r.is_ascii_whitespace() && v == b' '))
        };
        match self.doc.input_text().get(range.clone()) {
            Some(raw) if same_layout(raw, attr.value()) => range.start + offset,
            _ => range.start,
        }
    }

    /// The position of `name` of `node` if present, else of the element.
    pub fn at_attr_or_node(node: Node, name: &str) -> usize {
        node.attribute_node(name)
            .map_or(Self::at_node(node), |a| Self::at_value(&a))
    }

    /// Warns about every attribute of `node` not in `known`.
    pub fn check_attributes(&mut self, node: Node, known: &[&str]) {
        for attr in node.attributes() {
            if attr.namespace().is_some() || !known.contains(&attr.name()) {
                let hint = match suggestion(attr.name(), known) {
                    Some(known) => format!("did you mean `{known}`?"),
                    None if known.is_empty() => "it takes no attributes".to_string(),
                    None => format!("known: {}", known.join(", ")),
                };
                self.warning_at(
                    attr.range().start,
                    format!(
                        "unknown attribute `{}` on {} is ignored ({hint})",
                        shown(attr.name()),
                        tag(node)
                    ),
                );
            }
        }
    }

    /// The element children of `node`. Warns about unknown elements (not in `known`) and about
    /// text that is not whitespace; neither is returned.
    pub fn children<'n, 'm>(&mut self, node: Node<'n, 'm>, known: &[&str]) -> Vec<Node<'n, 'm>> {
        let mut out = Vec::new();
        for child in node.children() {
            if child.is_element() {
                let name = child.tag_name().name();
                if child.tag_name().namespace().is_none() && known.contains(&name) {
                    out.push(child);
                } else {
                    let expected = match suggestion(name, known) {
                        Some(known) => format!("did you mean <{known}>?"),
                        None if known.is_empty() => "it holds no elements".to_string(),
                        None => format!("known: {}", known.join(", ")),
                    };
                    self.warning_at(
                        Self::at_node(child),
                        format!(
                            "unknown element <{}> in {} is ignored ({expected})",
                            shown(name),
                            tag(node)
                        ),
                    );
                }
            } else if child.is_text() && !child.text().unwrap_or("").trim().is_empty() {
                self.warning_at(
                    Self::at_node(child),
                    format!("text inside {} is ignored", tag(node)),
                );
            }
        }
        out
    }

    /// The `<Blueprint>` inside the `<HH>` root, checked to be of kind `want` (`Unknown`:
    /// any). Reports a wrong root, a missing `<Blueprint>` and a wrong kind.
    pub fn blueprint(&mut self, want: Kind) -> Option<Node<'a, 'i>> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "HH" || root.tag_name().namespace().is_some() {
            self.error_at(
                Self::at_node(root),
                format!(
                    "the root element of a blueprint must be <HH>, not <{}>",
                    shown(root.tag_name().name())
                ),
            );
        }
        self.check_attributes(root, &[]);
        let kids = self.children(root, &["Blueprint"]);
        let bp = self.required_child(root, &kids, "Blueprint")?;
        self.check_attributes(bp, BLUEPRINT_ATTRS);
        let kind = kind_of(self.doc);
        if want != Kind::Unknown && kind != Kind::Unknown && kind != want {
            self.error_at(
                Self::at_node(bp),
                format!(
                    "this file is {}, but {} is expected here",
                    kind.describe(),
                    want.describe()
                ),
            );
            return None;
        }
        Some(bp)
    }

    /// The 1-based line an element starts on (for "the first is on line N" notes).
    pub fn line_of(&self, node: Node) -> u32 {
        self.line_col(Self::at_node(node)).0
    }

    /// The one child named `name` among `kids`, if any; a second one is an error.
    pub fn single<'n, 'm>(&mut self, kids: &[Node<'n, 'm>], name: &str) -> Option<Node<'n, 'm>> {
        let mut found = kids.iter().filter(|k| k.tag_name().name() == name);
        let first = found.next().copied();
        if let Some(first) = first {
            let (line, _) = self.line_col(Self::at_node(first));
            for extra in found {
                self.error_at(
                    Self::at_node(*extra),
                    format!("a second <{name}> (the first is on line {line})"),
                );
            }
        }
        first
    }

    /// Like [`Ctx::single`], with an error when there is none.
    pub fn required_child<'n, 'm>(
        &mut self,
        parent: Node,
        kids: &[Node<'n, 'm>],
        name: &str,
    ) -> Option<Node<'n, 'm>> {
        let found = self.single(kids, name);
        if found.is_none() {
            self.error_at(
                Self::at_node(parent),
                format!("{} has no <{name}> element (required)", tag(parent)),
            );
        }
        found
    }

    /// A required attribute: an error when absent.
    pub fn required_attr<'n, 'm>(
        &mut self,
        node: Node<'n, 'm>,
        name: &str,
    ) -> Option<Attribute<'n, 'm>> {
        let attr = node.attribute_node(name);
        if attr.is_none() {
            self.error_at(
                Self::at_node(node),
                format!("{} is missing the required attribute `{name}`", tag(node)),
            );
        }
        attr
    }

    /// A required string attribute.
    pub fn req_str<'n, 'm>(&mut self, node: Node<'n, 'm>, name: &str) -> Option<&'n str> {
        self.required_attr(node, name).map(|a| a.value())
    }

    /// Checks `v` against `range`, reporting at `pos`.
    fn check_range(&mut self, node: Node, name: &str, v: f32, range: Range, pos: usize) -> bool {
        if range.admits(v) {
            return true;
        }
        self.error_at(
            pos,
            format!(
                "`{name}` of {} must be {}, not {v}",
                tag(node),
                range.describe()
            ),
        );
        false
    }

    fn number_of(&mut self, node: Node, attr: &Attribute, range: Range) -> Option<f32> {
        match parse_number(attr.value()) {
            Ok(v) => self
                .check_range(node, attr.name(), v, range, Self::at_value(attr))
                .then_some(v),
            Err(why) => {
                self.error_at(
                    Self::at_value(attr),
                    format!("`{}` of {}: {why}", attr.name(), tag(node)),
                );
                None
            }
        }
    }

    /// A required number in `range`.
    pub fn req_f32<'n, 'm>(&mut self, node: Node<'n, 'm>, name: &str, range: Range) -> Option<f32> {
        let attr = self.required_attr(node, name)?;
        self.number_of(node, &attr, range)
    }

    /// An optional number in `range`.
    pub fn opt_f32<'n, 'm>(&mut self, node: Node<'n, 'm>, name: &str, range: Range) -> Got<f32> {
        match node.attribute_node(name) {
            None => Got::Absent,
            Some(attr) => match self.number_of(node, &attr, range) {
                Some(v) => Got::Value(v),
                None => Got::Bad,
            },
        }
    }

    /// Whitespace-separated numbers, each in `range`, at least `min_count` of them, exactly
    /// `exact` when given.
    fn numbers_of(
        &mut self,
        node: Node,
        attr: &Attribute,
        range: Range,
        min_count: usize,
        exact: Option<usize>,
    ) -> Option<Vec<f32>> {
        let value = attr.value();
        let toks = tokens(value);
        let count_ok = match exact {
            Some(n) => toks.len() == n,
            None => toks.len() >= min_count,
        };
        if !count_ok {
            let wanted = match exact {
                Some(n) => format!("{n}"),
                None => format!("at least {min_count}"),
            };
            self.error_at(
                Self::at_value(attr),
                format!(
                    "`{}` of {} needs {wanted} numbers separated by spaces, found {} in `{}`",
                    attr.name(),
                    tag(node),
                    toks.len(),
                    shown(value)
                ),
            );
            return None;
        }
        let mut out = Vec::with_capacity(toks.len());
        let mut ok = true;
        for (offset, tok) in toks {
            let pos = self.at_value_offset(attr, offset);
            match parse_number(tok) {
                Ok(v) => {
                    ok &= self.check_range(node, attr.name(), v, range, pos);
                    out.push(v);
                }
                Err(why) => {
                    self.error_at(pos, format!("`{}` of {}: {why}", attr.name(), tag(node)));
                    ok = false;
                }
            }
        }
        ok.then_some(out)
    }

    fn vec3_of(&mut self, node: Node, attr: &Attribute, range: Range) -> Option<Vrf> {
        let v = self.numbers_of(node, attr, range, 3, Some(3))?;
        Some([v[0], v[1], v[2]])
    }

    /// A required vector "x y z", each component in `range`.
    pub fn req_vec3<'n, 'm>(
        &mut self,
        node: Node<'n, 'm>,
        name: &str,
        range: Range,
    ) -> Option<Vrf> {
        let attr = self.required_attr(node, name)?;
        self.vec3_of(node, &attr, range)
    }

    /// An optional vector "x y z", each component in `range`.
    pub fn opt_vec3<'n, 'm>(&mut self, node: Node<'n, 'm>, name: &str, range: Range) -> Got<Vrf> {
        match node.attribute_node(name) {
            None => Got::Absent,
            Some(attr) => match self.vec3_of(node, &attr, range) {
                Some(v) => Got::Value(v),
                None => Got::Bad,
            },
        }
    }

    /// A required direction "x y z", normalized; zero length is an error.
    pub fn req_axis<'n, 'm>(&mut self, node: Node<'n, 'm>, name: &str) -> Option<Vrf> {
        let attr = self.required_attr(node, name)?;
        let v = self.vec3_of(node, &attr, Range::Any)?;
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(len.is_finite() && len > 1e-6) {
            self.error_at(
                Self::at_value(&attr),
                format!(
                    "`{name}` of {} is a direction and must not have zero length",
                    tag(node)
                ),
            );
            return None;
        }
        Some([v[0] / len, v[1] / len, v[2] / len])
    }

    /// An optional list of at least one number, each in `range`.
    pub fn opt_list<'n, 'm>(
        &mut self,
        node: Node<'n, 'm>,
        name: &str,
        range: Range,
    ) -> Got<Vec<f32>> {
        match node.attribute_node(name) {
            None => Got::Absent,
            Some(attr) => match self.numbers_of(node, &attr, range, 1, None) {
                Some(v) => Got::Value(v),
                None => Got::Bad,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_reject_nan_infinity_and_garbage() {
        assert_eq!(parse_number(" 2.5e3 "), Ok(2500.0));
        assert!(parse_number("NaN").is_err());
        assert!(parse_number("inf").is_err());
        assert!(parse_number("-infinity").is_err());
        assert!(parse_number("1e39").is_err(), "overflows f32");
        assert!(parse_number("1,5").is_err());
        assert!(parse_number("").is_err());
    }

    #[test]
    fn tokens_carry_their_byte_offsets() {
        assert_eq!(
            tokens("  1.0 \t-2  3"),
            vec![(2, "1.0"), (7, "-2"), (11, "3")]
        );
        assert!(tokens("   ").is_empty());
    }

    #[test]
    fn malformed_xml_is_reported_at_roxmltrees_position_without_repeating_it() {
        let e = parse_document("f.xml", "<HH>\n  <a></b>\n</HH>").unwrap_err();
        assert_eq!((e.line, e.column), (2, 6));
        assert!(e.message.starts_with("malformed XML: "), "{e}");
        assert!(!e.message.ends_with("2:6"), "{e}");
    }

    #[test]
    fn misspelt_names_get_a_suggestion() {
        let known = ["Drive", "Brake", "HandBrake", "SlipPeakLat", "SlipPeakLong"];
        assert_eq!(suggestion("drive", &known), Some("Drive"));
        assert_eq!(suggestion("Handbrake", &known), Some("HandBrake"));
        assert_eq!(suggestion("Brakes", &known), Some("Brake"));
        assert_eq!(suggestion("SlipPeakLon", &known), Some("SlipPeakLong"));
        assert_eq!(suggestion("Colour", &known), None);
        assert_eq!(suggestion("x", &known), None);
    }

    #[test]
    fn long_values_are_cut_short_in_messages() {
        let long = "x".repeat(100);
        assert_eq!(shown(&long).chars().count(), 43);
        assert_eq!(shown(" ab "), "ab");
    }
}

//! A GenICam feature as the device's XML declares it (type, access, range, increment, unit,
//! entries), read from Aravis's node tree, and the checks a write must pass before it reaches
//! the device. Aravis itself does not check ranges by default and writes what it is given; a
//! camera fed an out-of-range exposure clamps, ignores or faults depending on its vendor, so the
//! check is made here, the same for every camera.

use std::ffi::{CString, c_void};
use std::fmt;

use crate::error::{Error, FeatureError, checked, string};
use crate::ffi::{self, ArvGcNode};

/// What kind of value a feature holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeatureKind {
    Integer,
    Float,
    Boolean,
    /// One of named entries ("Mono8", "BayerRG8").
    Enumeration,
    String,
    /// Executed, holds no value (TriggerSoftware, AcquisitionStart).
    Command,
    /// A group of features.
    Category,
    /// A node rovisd does not read (a register block, a port).
    Other,
}

impl FeatureKind {
    /// How an operator reads the kind in an error ("an integer").
    pub fn article_name(self) -> &'static str {
        match self {
            FeatureKind::Integer => "an integer",
            FeatureKind::Float => "a number",
            FeatureKind::Boolean => "a boolean (true or false)",
            FeatureKind::Enumeration => "an enumeration",
            FeatureKind::String => "a string",
            FeatureKind::Command => "a command (executed, not set)",
            FeatureKind::Category => "a category (a group of features)",
            FeatureKind::Other => "a node rovisd does not set",
        }
    }
}

/// Whether a feature can be read and written now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    ReadOnly,
    WriteOnly,
    ReadWrite,
    /// Declared but not available in the device's present state (locked while acquiring, or
    /// switched off by another feature).
    NotAvailable,
}

/// A feature's value, as read or to be written.
#[derive(Debug, Clone, PartialEq)]
pub enum FeatureValue {
    Integer(i64),
    Float(f64),
    Boolean(bool),
    /// An enumeration's entry or a string feature's text.
    Text(String),
}

impl fmt::Display for FeatureValue {
    fn fmt(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FeatureValue::Integer(value) => write!(formatter, "{value}"),
            FeatureValue::Float(value) => write!(formatter, "{value}"),
            FeatureValue::Boolean(value) => write!(formatter, "{value}"),
            FeatureValue::Text(value) => write!(formatter, "'{value}'"),
        }
    }
}

/// The values a numeric feature allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    Integer { min: i64, max: i64, increment: i64 },
    Float { min: f64, max: f64 },
}

impl fmt::Display for Range {
    fn fmt(&self, formatter: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Range::Integer {
                min,
                max,
                increment,
            } if increment > 1 => write!(formatter, "{min}..={max} in steps of {increment}"),
            Range::Integer { min, max, .. } => write!(formatter, "{min}..={max}"),
            Range::Float { min, max } => write!(formatter, "{min}..={max}"),
        }
    }
}

/// A feature as the device declares it, with its present value.
#[derive(Debug, Clone, PartialEq)]
pub struct Feature {
    pub name: String,
    pub display_name: String,
    pub description: String,
    pub kind: FeatureKind,
    pub access: Access,
    /// None for a command, a category, or a feature that cannot be read now.
    pub value: Option<FeatureValue>,
    pub range: Option<Range>,
    /// The XML's unit ("us", "dB"), empty when it declares none.
    pub unit: String,
    /// An enumeration's entries available now.
    pub entries: Vec<String>,
}

/// A node of the device's feature tree, borrowed from its camera.
pub(crate) struct Node {
    pub raw: *mut ArvGcNode,
    pub name: String,
}

impl Node {
    fn is_a(&self, type_of: unsafe extern "C" fn() -> ffi::GType) -> bool {
        // SAFETY: `raw` is a live GObject of the camera's tree; the type getters are pure.
        unsafe { ffi::g_type_check_instance_is_a(self.raw.cast::<c_void>(), type_of()) != 0 }
    }

    pub fn kind(&self) -> FeatureKind {
        // Enumerations and booleans also answer the integer interface: most specific first.
        if self.is_a(ffi::arv_gc_category_get_type) {
            FeatureKind::Category
        } else if self.is_a(ffi::arv_gc_command_get_type) {
            FeatureKind::Command
        } else if self.is_a(ffi::arv_gc_enumeration_get_type) {
            FeatureKind::Enumeration
        } else if self.is_a(ffi::arv_gc_boolean_get_type) {
            FeatureKind::Boolean
        } else if self.is_a(ffi::arv_gc_float_get_type) {
            FeatureKind::Float
        } else if self.is_a(ffi::arv_gc_integer_get_type) {
            FeatureKind::Integer
        } else if self.is_a(ffi::arv_gc_string_get_type) {
            FeatureKind::String
        } else {
            FeatureKind::Other
        }
    }

    fn device_error(&self, action: &str, message: String) -> Error {
        Error::Device(format!("cannot {action} '{}': {message}", self.name))
    }

    pub fn access(&self) -> Access {
        // SAFETY: `raw` is a feature node of a live tree.
        let (available, implemented) = unsafe {
            (
                checked(|error| ffi::arv_gc_feature_node_is_available(self.raw, error)),
                checked(|error| ffi::arv_gc_feature_node_is_implemented(self.raw, error)),
            )
        };
        if available != Ok(1) || implemented != Ok(1) {
            return Access::NotAvailable;
        }
        // SAFETY: as above.
        match unsafe { ffi::arv_gc_feature_node_get_actual_access_mode(self.raw) } {
            ffi::ARV_GC_ACCESS_MODE_RO => Access::ReadOnly,
            ffi::ARV_GC_ACCESS_MODE_WO => Access::WriteOnly,
            _ => Access::ReadWrite,
        }
    }

    pub fn range(&self, kind: FeatureKind) -> Result<Option<Range>, Error> {
        let fail = |message| self.device_error("read the range of", message);
        // SAFETY: the node answers the interface its kind names.
        unsafe {
            Ok(match kind {
                FeatureKind::Integer => Some(Range::Integer {
                    min: checked(|error| ffi::arv_gc_integer_get_min(self.raw, error))
                        .map_err(fail)?,
                    max: checked(|error| ffi::arv_gc_integer_get_max(self.raw, error))
                        .map_err(fail)?,
                    increment: checked(|error| ffi::arv_gc_integer_get_inc(self.raw, error))
                        .map_err(fail)?
                        .max(1),
                }),
                FeatureKind::Float => Some(Range::Float {
                    min: checked(|error| ffi::arv_gc_float_get_min(self.raw, error))
                        .map_err(fail)?,
                    max: checked(|error| ffi::arv_gc_float_get_max(self.raw, error))
                        .map_err(fail)?,
                }),
                _ => None,
            })
        }
    }

    pub fn entries(&self) -> Result<Vec<String>, Error> {
        let mut count = 0u32;
        // SAFETY: an enumeration node; the answered array (not its strings, which the tree
        // keeps) is ours to free.
        unsafe {
            let array = checked(|error| {
                ffi::arv_gc_enumeration_dup_available_string_values(self.raw, &mut count, error)
            })
            .map_err(|message| self.device_error("list the entries of", message))?;
            if array.is_null() {
                return Ok(Vec::new());
            }
            let entries = (0..count as usize)
                .filter_map(|index| string(*array.add(index)))
                .collect();
            ffi::g_free(array.cast());
            Ok(entries)
        }
    }

    pub fn value(&self, kind: FeatureKind) -> Result<Option<FeatureValue>, Error> {
        let fail = |message| self.device_error("read", message);
        // SAFETY: the node answers the interface its kind names; strings are copied at once.
        unsafe {
            Ok(Some(match kind {
                FeatureKind::Integer => FeatureValue::Integer(
                    checked(|error| ffi::arv_gc_integer_get_value(self.raw, error))
                        .map_err(fail)?,
                ),
                FeatureKind::Float => FeatureValue::Float(
                    checked(|error| ffi::arv_gc_float_get_value(self.raw, error)).map_err(fail)?,
                ),
                FeatureKind::Boolean => FeatureValue::Boolean(
                    checked(|error| ffi::arv_gc_boolean_get_value(self.raw, error))
                        .map_err(fail)?
                        != 0,
                ),
                FeatureKind::Enumeration => FeatureValue::Text(
                    string(
                        checked(|error| ffi::arv_gc_enumeration_get_string_value(self.raw, error))
                            .map_err(fail)?,
                    )
                    .unwrap_or_default(),
                ),
                FeatureKind::String => FeatureValue::Text(
                    string(
                        checked(|error| ffi::arv_gc_string_get_value(self.raw, error))
                            .map_err(fail)?,
                    )
                    .unwrap_or_default(),
                ),
                _ => return Ok(None),
            }))
        }
    }

    pub fn describe(&self) -> Result<Feature, Error> {
        let kind = self.kind();
        let access = self.access();
        let readable = matches!(access, Access::ReadOnly | Access::ReadWrite);
        let numeric = matches!(kind, FeatureKind::Integer | FeatureKind::Float);
        // SAFETY: a live feature node; the strings are the tree's, copied at once.
        let (display_name, description, unit) = unsafe {
            let unit = match kind {
                FeatureKind::Integer => string(ffi::arv_gc_integer_get_unit(self.raw)),
                FeatureKind::Float => string(ffi::arv_gc_float_get_unit(self.raw)),
                _ => None,
            };
            (
                string(ffi::arv_gc_feature_node_get_display_name(self.raw)),
                string(ffi::arv_gc_feature_node_get_description(self.raw))
                    .or_else(|| string(ffi::arv_gc_feature_node_get_tooltip(self.raw))),
                unit,
            )
        };
        Ok(Feature {
            name: self.name.clone(),
            display_name: display_name.unwrap_or_else(|| self.name.clone()),
            description: description.unwrap_or_default(),
            kind,
            access,
            value: if readable { self.value(kind)? } else { None },
            range: if numeric && access != Access::NotAvailable {
                self.range(kind)?
            } else {
                None
            },
            unit: unit.unwrap_or_default(),
            entries: if kind == FeatureKind::Enumeration && access != Access::NotAvailable {
                self.entries()?
            } else {
                Vec::new()
            },
        })
    }

    /// Checks `value` against the feature's declaration, then writes it. Nothing is written
    /// when a check fails.
    pub fn set(&self, value: &FeatureValue) -> Result<(), Error> {
        let name = || self.name.clone();
        let kind = self.kind();
        match self.access() {
            Access::ReadOnly => return Err(FeatureError::ReadOnly { name: name() }.into()),
            Access::NotAvailable => {
                return Err(FeatureError::Unavailable { name: name() }.into());
            }
            Access::WriteOnly | Access::ReadWrite => {}
        }
        let wrong_type = || FeatureError::WrongType {
            name: name(),
            expected: kind.article_name(),
            given: describe_given(value),
        };
        let out_of_range = |range: Range| FeatureError::OutOfRange {
            name: name(),
            value: value.to_string(),
            range: with_unit(range, self),
        };
        let fail = |message| self.device_error("write", message);
        // SAFETY: each arm calls the interface the node's kind answers; CStrings outlive calls.
        unsafe {
            match (kind, value) {
                (FeatureKind::Integer, FeatureValue::Integer(_) | FeatureValue::Float(_)) => {
                    let number = match *value {
                        FeatureValue::Integer(number) => number,
                        FeatureValue::Float(number)
                            if number.fract() == 0.0 && number.abs() < 9.0e15 =>
                        {
                            number as i64
                        }
                        _ => return Err(wrong_type().into()),
                    };
                    let Some(
                        range @ Range::Integer {
                            min,
                            max,
                            increment,
                        },
                    ) = self.range(kind)?
                    else {
                        unreachable!("an integer feature has an integer range")
                    };
                    let on_step = (number - min) % increment.max(1) == 0;
                    if number < min || number > max || !on_step {
                        return Err(out_of_range(range).into());
                    }
                    checked(|error| ffi::arv_gc_integer_set_value(self.raw, number, error))
                        .map_err(fail)
                }
                (FeatureKind::Float, FeatureValue::Integer(_) | FeatureValue::Float(_)) => {
                    let number = match *value {
                        FeatureValue::Integer(number) => number as f64,
                        FeatureValue::Float(number) => number,
                        _ => unreachable!(),
                    };
                    let Some(range @ Range::Float { min, max }) = self.range(kind)? else {
                        unreachable!("a float feature has a float range")
                    };
                    if !number.is_finite() || number < min || number > max {
                        return Err(out_of_range(range).into());
                    }
                    checked(|error| ffi::arv_gc_float_set_value(self.raw, number, error))
                        .map_err(fail)
                }
                (FeatureKind::Boolean, FeatureValue::Boolean(flag)) => checked(|error| {
                    ffi::arv_gc_boolean_set_value(self.raw, i32::from(*flag), error)
                })
                .map_err(fail),
                (FeatureKind::Enumeration, FeatureValue::Text(entry)) => {
                    let entries = self.entries()?;
                    if !entries.iter().any(|known| known == entry) {
                        return Err(FeatureError::NotAnEntry {
                            name: name(),
                            value: entry.clone(),
                            entries: entries.join(", "),
                        }
                        .into());
                    }
                    let entry = CString::new(entry.as_str()).map_err(|_| wrong_type())?;
                    checked(|error| {
                        ffi::arv_gc_enumeration_set_string_value(self.raw, entry.as_ptr(), error)
                    })
                    .map(|_| ())
                    .map_err(fail)
                }
                (FeatureKind::String, FeatureValue::Text(text)) => {
                    let text = CString::new(text.as_str()).map_err(|_| wrong_type())?;
                    checked(|error| ffi::arv_gc_string_set_value(self.raw, text.as_ptr(), error))
                        .map_err(fail)
                }
                _ => Err(wrong_type().into()),
            }
        }
    }

    /// Executes a command feature.
    pub fn execute(&self) -> Result<(), Error> {
        let kind = self.kind();
        if kind != FeatureKind::Command {
            return Err(FeatureError::WrongType {
                name: self.name.clone(),
                expected: kind.article_name(),
                given: "a command to execute".into(),
            }
            .into());
        }
        if self.access() == Access::NotAvailable {
            return Err(FeatureError::Unavailable {
                name: self.name.clone(),
            }
            .into());
        }
        // SAFETY: a command node of a live tree.
        checked(|error| unsafe { ffi::arv_gc_command_execute(self.raw, error) })
            .map_err(|message| self.device_error("execute", message))
    }
}

fn describe_given(value: &FeatureValue) -> String {
    match value {
        FeatureValue::Integer(number) => format!("the integer {number}"),
        FeatureValue::Float(number) => format!("the number {number}"),
        FeatureValue::Boolean(flag) => format!("the boolean {flag}"),
        FeatureValue::Text(text) => format!("the text '{text}'"),
    }
}

fn with_unit(range: Range, node: &Node) -> String {
    // SAFETY: a numeric node of a live tree; the unit string is copied at once.
    let unit = unsafe {
        match range {
            Range::Integer { .. } => string(ffi::arv_gc_integer_get_unit(node.raw)),
            Range::Float { .. } => string(ffi::arv_gc_float_get_unit(node.raw)),
        }
    };
    match unit.filter(|unit| !unit.is_empty()) {
        Some(unit) => format!("{range} {unit}"),
        None => range.to_string(),
    }
}

//! One cell of a v2 table as a plain value, read from and written to Arrow arrays of the types
//! Waymo's components use (scalars, strings, binaries, lists and fixed-size lists of numbers).
//! Reading is lenient where Waymo's own files are: a float column may be `float` or `double`
//! (the public `vehicle_pose` sample stores its transforms as `float`), an integer column any
//! width, a list a `list` or a `fixed_size_list`.

use arrow_array::builder::{
    BinaryBuilder, BooleanBuilder, FixedSizeListBuilder, Float32Builder, Float64Builder, Int8Builder,
    Int32Builder, Int64Builder, ListBuilder, StringBuilder,
};
use arrow_array::cast::AsArray;
use arrow_array::types::{
    Float32Type, Float64Type, Int8Type, Int16Type, Int32Type, Int64Type, UInt8Type, UInt16Type, UInt32Type,
};
use arrow_array::{Array, ArrayRef};
use arrow_schema::DataType;
use std::sync::Arc;

/// A cell's value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// Null (or a column the file does not have).
    Null,
    /// Any integer column.
    Int(i64),
    /// A `float` column.
    F32(f32),
    /// A `double` column.
    F64(f64),
    /// A boolean column.
    Bool(bool),
    /// A string column.
    Str(String),
    /// A binary column (JPEG, PNG).
    Bin(Vec<u8>),
    /// A list of `float`.
    F32s(Vec<f32>),
    /// A list of `double`.
    F64s(Vec<f64>),
    /// A list of integers.
    Ints(Vec<i64>),
    /// A list of booleans.
    Bools(Vec<bool>),
}

impl Value {
    /// The value as a double (from a `float` or `double` cell); `None` when null.
    pub fn f64(&self) -> Result<Option<f64>, String> {
        match self {
            Value::Null => Ok(None),
            Value::F64(v) => Ok(Some(*v)),
            Value::F32(v) => Ok(Some(f64::from(*v))),
            other => Err(format!("expected a number, found {}", other.kind())),
        }
    }

    /// The value as a float (from a `float` cell, or a `double` one rounded); `None` when null.
    pub fn f32(&self) -> Result<Option<f32>, String> {
        match self {
            Value::F32(v) => Ok(Some(*v)),
            #[allow(clippy::cast_possible_truncation)]
            Value::F64(v) => Ok(Some(*v as f32)),
            Value::Null => Ok(None),
            other => Err(format!("expected a number, found {}", other.kind())),
        }
    }

    /// The value as an integer; `None` when null.
    pub fn int(&self) -> Result<Option<i64>, String> {
        match self {
            Value::Null => Ok(None),
            Value::Int(v) => Ok(Some(*v)),
            other => Err(format!("expected an integer, found {}", other.kind())),
        }
    }

    /// The value as an `i32`, checked; `None` when null.
    pub fn i32(&self) -> Result<Option<i32>, String> {
        self.int()?.map(|v| i32::try_from(v).map_err(|_| format!("{v} does not fit in 32 bits"))).transpose()
    }

    /// The value as a string; `None` when null.
    pub fn str(self) -> Result<Option<String>, String> {
        match self {
            Value::Null => Ok(None),
            Value::Str(s) => Ok(Some(s)),
            other => Err(format!("expected a string, found {}", other.kind())),
        }
    }

    /// The value as bytes; `None` when null.
    pub fn bin(self) -> Result<Option<Vec<u8>>, String> {
        match self {
            Value::Null => Ok(None),
            Value::Bin(b) => Ok(Some(b)),
            other => Err(format!("expected binary, found {}", other.kind())),
        }
    }

    /// The value as a list of doubles (from `float` or `double` items); `None` when null.
    pub fn f64s(self) -> Result<Option<Vec<f64>>, String> {
        match self {
            Value::Null => Ok(None),
            Value::F64s(v) => Ok(Some(v)),
            Value::F32s(v) => Ok(Some(v.into_iter().map(f64::from).collect())),
            other => Err(format!("expected a list of numbers, found {}", other.kind())),
        }
    }

    /// The value as a list of floats (from `float` items); `None` when null.
    pub fn f32s(self) -> Result<Option<Vec<f32>>, String> {
        match self {
            Value::Null => Ok(None),
            Value::F32s(v) => Ok(Some(v)),
            #[allow(clippy::cast_possible_truncation)]
            Value::F64s(v) => Ok(Some(v.into_iter().map(|x| x as f32).collect())),
            other => Err(format!("expected a list of numbers, found {}", other.kind())),
        }
    }

    /// The value as a list of integers; `None` when null.
    pub fn ints(self) -> Result<Option<Vec<i64>>, String> {
        match self {
            Value::Null => Ok(None),
            Value::Ints(v) => Ok(Some(v)),
            other => Err(format!("expected a list of integers, found {}", other.kind())),
        }
    }

    fn kind(&self) -> &'static str {
        match self {
            Value::Null => "null",
            Value::Int(_) => "an integer",
            Value::F32(_) | Value::F64(_) => "a number",
            Value::Bool(_) => "a boolean",
            Value::Str(_) => "a string",
            Value::Bin(_) => "binary",
            Value::F32s(_) | Value::F64s(_) => "a list of numbers",
            Value::Ints(_) => "a list of integers",
            Value::Bools(_) => "a list of booleans",
        }
    }
}

/// Read row `row` of `array`.
pub fn read(array: &dyn Array, row: usize) -> Result<Value, String> {
    if row >= array.len() {
        return Err(format!("row {row} is past the array's {} rows", array.len()));
    }
    if array.is_null(row) {
        return Ok(Value::Null);
    }
    if let Some(v) = scalar(array, row) {
        return Ok(v);
    }
    let items: ArrayRef = if let Some(l) = array.as_list_opt::<i32>() {
        l.value(row)
    } else if let Some(l) = array.as_list_opt::<i64>() {
        l.value(row)
    } else if let Some(l) = array.as_fixed_size_list_opt() {
        l.value(row)
    } else {
        return Err(format!("unsupported column type {}", array.data_type()));
    };
    list_items(items.as_ref())
}

fn scalar(array: &dyn Array, row: usize) -> Option<Value> {
    macro_rules! int {
        ($t:ty) => {
            if let Some(a) = array.as_primitive_opt::<$t>() {
                return Some(Value::Int(i64::from(a.value(row))));
            }
        };
    }
    int!(Int8Type);
    int!(Int16Type);
    int!(Int32Type);
    int!(Int64Type);
    int!(UInt8Type);
    int!(UInt16Type);
    int!(UInt32Type);
    if let Some(a) = array.as_primitive_opt::<Float32Type>() {
        return Some(Value::F32(a.value(row)));
    }
    if let Some(a) = array.as_primitive_opt::<Float64Type>() {
        return Some(Value::F64(a.value(row)));
    }
    if let Some(a) = array.as_boolean_opt() {
        return Some(Value::Bool(a.value(row)));
    }
    if let Some(a) = array.as_string_opt::<i32>() {
        return Some(Value::Str(a.value(row).to_owned()));
    }
    if let Some(a) = array.as_string_opt::<i64>() {
        return Some(Value::Str(a.value(row).to_owned()));
    }
    if let Some(a) = array.as_binary_opt::<i32>() {
        return Some(Value::Bin(a.value(row).to_vec()));
    }
    if let Some(a) = array.as_binary_opt::<i64>() {
        return Some(Value::Bin(a.value(row).to_vec()));
    }
    None
}

/// A list's items; a null item is an error (Waymo's lists hold none).
fn list_items(items: &dyn Array) -> Result<Value, String> {
    if items.null_count() > 0 {
        return Err(format!("a list holds {} null items", items.null_count()));
    }
    macro_rules! ints {
        ($t:ty) => {
            if let Some(a) = items.as_primitive_opt::<$t>() {
                return Ok(Value::Ints(a.values().iter().map(|v| i64::from(*v)).collect()));
            }
        };
    }
    if let Some(a) = items.as_primitive_opt::<Float32Type>() {
        return Ok(Value::F32s(a.values().to_vec()));
    }
    if let Some(a) = items.as_primitive_opt::<Float64Type>() {
        return Ok(Value::F64s(a.values().to_vec()));
    }
    ints!(Int8Type);
    ints!(Int16Type);
    ints!(Int32Type);
    ints!(Int64Type);
    if let Some(a) = items.as_boolean_opt() {
        return Ok(Value::Bools(a.iter().map(|b| b.unwrap_or(false)).collect()));
    }
    Err(format!("unsupported list item type {}", items.data_type()))
}

/// Build an array of type `data_type` from `values` (one per row).
pub fn build(data_type: &DataType, values: Vec<Value>) -> Result<ArrayRef, String> {
    macro_rules! prim {
        ($builder:ty, $get:expr) => {{
            let mut b = <$builder>::new();
            for v in values {
                b.append_option($get(v)?);
            }
            Ok(Arc::new(b.finish()) as ArrayRef)
        }};
    }
    match data_type {
        DataType::Int8 => prim!(Int8Builder, |v: Value| narrow::<i8>(v.int()?)),
        DataType::Int32 => prim!(Int32Builder, |v: Value| narrow::<i32>(v.int()?)),
        DataType::Int64 => prim!(Int64Builder, |v: Value| v.int()),
        DataType::Float32 => prim!(Float32Builder, |v: Value| v.f32()),
        DataType::Float64 => prim!(Float64Builder, |v: Value| v.f64()),
        DataType::Utf8 => prim!(StringBuilder, |v: Value| v.str()),
        DataType::Binary => prim!(BinaryBuilder, |v: Value| v.bin()),
        DataType::List(item) => build_list(item.data_type(), values),
        DataType::FixedSizeList(item, len) => build_fixed_list(item.data_type(), *len, values),
        other => Err(format!("cannot write a column of type {other}")),
    }
}

fn narrow<T: TryFrom<i64>>(v: Option<i64>) -> Result<Option<T>, String> {
    v.map(|x| T::try_from(x).map_err(|_| format!("{x} does not fit the column's integer type"))).transpose()
}

fn build_list(item: &DataType, values: Vec<Value>) -> Result<ArrayRef, String> {
    macro_rules! list {
        ($builder:ty, $items:expr) => {{
            let mut b = ListBuilder::new(<$builder>::new());
            for v in values {
                match $items(v)? {
                    Some(items) => {
                        for x in items {
                            b.values().append_value(x);
                        }
                        b.append(true);
                    }
                    None => b.append(false),
                }
            }
            Ok(Arc::new(b.finish()) as ArrayRef)
        }};
    }
    let ints = |v: Value| v.ints();
    match item {
        DataType::Float32 => list!(Float32Builder, |v: Value| v.f32s()),
        DataType::Float64 => list!(Float64Builder, |v: Value| v.f64s()),
        DataType::Int8 => list!(Int8Builder, |v: Value| ints(v)?.map(narrow_all::<i8>).transpose()),
        DataType::Int32 => list!(Int32Builder, |v: Value| ints(v)?.map(narrow_all::<i32>).transpose()),
        DataType::Boolean => list!(BooleanBuilder, |v: Value| match v {
            Value::Null => Ok(None),
            Value::Bools(b) => Ok(Some(b)),
            other => Err(format!("expected a list of booleans, found {}", other.kind())),
        }),
        other => Err(format!("cannot write a list of {other}")),
    }
}

fn narrow_all<T: TryFrom<i64>>(v: Vec<i64>) -> Result<Vec<T>, String> {
    v.into_iter()
        .map(|x| T::try_from(x).map_err(|_| format!("{x} does not fit the list's integer type")))
        .collect()
}

fn build_fixed_list(item: &DataType, len: i32, values: Vec<Value>) -> Result<ArrayRef, String> {
    let n = usize::try_from(len).map_err(|_| format!("fixed list length {len}"))?;
    macro_rules! fixed {
        ($builder:ty, $items:expr, $zero:expr) => {{
            let mut b = FixedSizeListBuilder::new(<$builder>::new(), len);
            for v in values {
                match $items(v)? {
                    Some(items) if items.len() == n => {
                        for x in items {
                            b.values().append_value(x);
                        }
                        b.append(true);
                    }
                    Some(items) => return Err(format!("expected {n} values, got {}", items.len())),
                    None => {
                        for _ in 0..n {
                            b.values().append_value($zero);
                        }
                        b.append(false);
                    }
                }
            }
            Ok(Arc::new(b.finish()) as ArrayRef)
        }};
    }
    match item {
        DataType::Float64 => fixed!(Float64Builder, |v: Value| v.f64s(), 0.0),
        DataType::Int32 => fixed!(Int32Builder, |v: Value| v.ints()?.map(narrow_all::<i32>).transpose(), 0),
        other => Err(format!("cannot write a fixed-size list of {other}")),
    }
}

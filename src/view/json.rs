//! A Parquet manifest as JSON rows, every column kept (the page shows the
//! case's numbers from them and filters on the text columns).

use crate::export::read_parquet_rows;
use polars::prelude::*;
use serde_json::{Map, Number, Value};
use std::path::Path;

/// One JSON value of a cell: numbers (NaN / infinite as null), strings,
/// booleans, lists of them; other types as their text.
fn cell(v: AnyValue) -> Value {
    let num = |x: f64| Number::from_f64(x).map_or(Value::Null, Value::Number);
    match v {
        AnyValue::Null => Value::Null,
        AnyValue::Boolean(b) => Value::Bool(b),
        AnyValue::String(s) => Value::String(s.to_string()),
        AnyValue::StringOwned(s) => Value::String(s.to_string()),
        AnyValue::UInt8(x) => x.into(),
        AnyValue::UInt16(x) => x.into(),
        AnyValue::UInt32(x) => x.into(),
        AnyValue::UInt64(x) => x.into(),
        AnyValue::Int8(x) => x.into(),
        AnyValue::Int16(x) => x.into(),
        AnyValue::Int32(x) => x.into(),
        AnyValue::Int64(x) => x.into(),
        AnyValue::Float32(x) => num(x as f64),
        AnyValue::Float64(x) => num(x),
        AnyValue::List(s) => Value::Array(s.iter().map(cell).collect()),
        other => Value::String(other.to_string()),
    }
}

/// Every row of the Parquet file at `path` as a JSON object, in file order.
pub fn parquet_json(path: &Path) -> Result<Vec<Value>, String> {
    let df = read_parquet_rows(path).map_err(|e| e.to_string())?;
    let names: Vec<String> = df
        .get_column_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let cols = df.columns();
    let mut rows = vec![Map::new(); df.height()];
    for (name, col) in names.iter().zip(cols) {
        let s = col.as_materialized_series();
        for (i, v) in s.iter().enumerate() {
            rows[i].insert(name.clone(), cell(v));
        }
    }
    Ok(rows.into_iter().map(Value::Object).collect())
}

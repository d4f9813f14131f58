//! One component file: its footer read once, rows read in batches of projected columns (only
//! the columns asked for are decoded), positions mapped back to (row group, row) for errors.

use crate::error::V2Error;
use crate::schema::Component;
use crate::value::{self, Value};
use arrow_array::{ArrayRef, RecordBatch};
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::{
    ArrowReaderMetadata, ArrowReaderOptions, ParquetRecordBatchReaderBuilder,
};
use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// An open component file.
pub(crate) struct Table {
    pub path: PathBuf,
    pub component: Component,
    file: File,
    metadata: ArrowReaderMetadata,
    /// First row of each row group, and the total after the last.
    row_group_starts: Vec<usize>,
}

/// A column to read: its full name and whether the file must have it.
#[derive(Clone, Debug)]
pub(crate) struct Col {
    pub name: String,
    pub required: bool,
}

impl Col {
    pub fn key(name: &str) -> Self {
        Col { name: name.to_owned(), required: true }
    }
    pub fn data(component: Component, field: &str) -> Self {
        Col { name: component.column(field), required: true }
    }
    pub fn optional(component: Component, field: &str) -> Self {
        Col { name: component.column(field), required: false }
    }
}

impl Table {
    pub fn open(path: &Path, component: Component) -> Result<Arc<Self>, V2Error> {
        let file = File::open(path).map_err(|source| V2Error::Io { path: path.to_owned(), source })?;
        let metadata = ArrowReaderMetadata::load(&file, ArrowReaderOptions::new()).map_err(|e| {
            let cause = e.to_string();
            let cause = cause.trim_start_matches("Parquet error: ");
            V2Error::Parquet {
                path: path.to_owned(),
                component,
                message: format!("not a readable Parquet file ({cause})"),
            }
        })?;
        let mut row_group_starts = vec![0usize];
        for rg in metadata.metadata().row_groups() {
            let rows = usize::try_from(rg.num_rows()).map_err(|_| V2Error::Parquet {
                path: path.to_owned(),
                component,
                message: format!("a row group claims {} rows", rg.num_rows()),
            })?;
            let last = row_group_starts.last().copied().unwrap_or(0);
            row_group_starts.push(last.saturating_add(rows));
        }
        Ok(Arc::new(Table { path: path.to_owned(), component, file, metadata, row_group_starts }))
    }

    /// Rows in the file.
    pub fn rows(&self) -> usize {
        self.row_group_starts.last().copied().unwrap_or(0)
    }

    /// (row group, row within it) of a file row.
    pub fn locate(&self, row: usize) -> (usize, usize) {
        let g = self.row_group_starts.partition_point(|start| *start <= row).saturating_sub(1);
        (g, row - self.row_group_starts.get(g).copied().unwrap_or(0))
    }

    pub fn row_error(&self, row: usize, message: impl Into<String>) -> V2Error {
        let (row_group, row) = self.locate(row);
        V2Error::Row {
            path: self.path.clone(),
            component: self.component,
            row_group,
            row,
            message: message.into(),
        }
    }

    /// The rows of `cols` in batches of at most `batch_size` rows.
    pub fn batches(self: &Arc<Self>, cols: &[Col], batch_size: usize) -> Result<Batches, V2Error> {
        let descr = self.metadata.metadata().file_metadata().schema_descr();
        let roots: HashMap<&str, usize> =
            descr.root_schema().get_fields().iter().enumerate().map(|(i, f)| (f.name(), i)).collect();
        let mut indices = Vec::new();
        for col in cols {
            match roots.get(col.name.as_str()) {
                Some(i) => indices.push(*i),
                None if col.required => {
                    return Err(V2Error::MissingColumn {
                        path: self.path.clone(),
                        component: self.component,
                        column: col.name.clone(),
                    });
                }
                None => {}
            }
        }
        let file = self.file.try_clone().map_err(|source| V2Error::Io { path: self.path.clone(), source })?;
        let reader = ParquetRecordBatchReaderBuilder::new_with_metadata(file, self.metadata.clone())
            .with_projection(ProjectionMask::roots(descr, indices))
            .with_batch_size(batch_size.max(1))
            .build()
            .map_err(|e| self.parquet_error(&e))?;
        Ok(Batches { table: Arc::clone(self), reader, next_row: 0 })
    }

    fn parquet_error(&self, e: &dyn std::fmt::Display) -> V2Error {
        let message = e.to_string().trim_start_matches("Parquet error: ").to_owned();
        V2Error::Parquet { path: self.path.clone(), component: self.component, message }
    }
}

/// Batches of rows, in file order.
pub(crate) struct Batches {
    table: Arc<Table>,
    reader: parquet::arrow::arrow_reader::ParquetRecordBatchReader,
    next_row: usize,
}

impl Batches {
    /// The next batch, or `None` after the last row.
    pub fn next_batch(&mut self) -> Result<Option<Rows<'_>>, V2Error> {
        match self.reader.next() {
            None => {
                if self.next_row < self.table.rows() {
                    return Err(self
                        .table
                        .row_error(self.next_row, "the file ends before its metadata says"));
                }
                Ok(None)
            }
            Some(Err(e)) => Err(self.table.row_error(self.next_row, format!("cannot decode: {e}"))),
            Some(Ok(batch)) => {
                let first_row = self.next_row;
                self.next_row += batch.num_rows();
                Ok(Some(Rows { table: &self.table, batch, first_row }))
            }
        }
    }

    /// Every remaining row, decoded by `decode` (given the rows and the index within them).
    pub fn collect<T>(
        mut self,
        mut decode: impl FnMut(&Rows<'_>, usize) -> Result<T, V2Error>,
    ) -> Result<Vec<T>, V2Error> {
        let mut out = Vec::new();
        while let Some(rows) = self.next_batch()? {
            for i in 0..rows.len() {
                out.push(decode(&rows, i)?);
            }
        }
        Ok(out)
    }
}

/// One batch of rows.
pub(crate) struct Rows<'a> {
    pub table: &'a Table,
    batch: RecordBatch,
    first_row: usize,
}

impl Rows<'_> {
    pub fn len(&self) -> usize {
        self.batch.num_rows()
    }

    /// The file row of batch row `i`.
    pub fn file_row(&self, i: usize) -> usize {
        self.first_row + i
    }

    fn column(&self, name: &str) -> Option<&ArrayRef> {
        self.batch.column_by_name(name)
    }

    /// The value of column `name` at batch row `i` (null where the file lacks an optional column).
    pub fn get(&self, name: &str, i: usize) -> Result<Value, V2Error> {
        match self.column(name) {
            None => Ok(Value::Null),
            Some(a) => value::read(a.as_ref(), i).map_err(|m| self.error(i, format!("`{name}`: {m}"))),
        }
    }

    /// Like [`Rows::get`], converted by `f`; the conversion's message names the column.
    pub fn with<T>(
        &self,
        name: &str,
        i: usize,
        f: impl FnOnce(Value) -> Result<T, String>,
    ) -> Result<T, V2Error> {
        f(self.get(name, i)?).map_err(|m| self.error(i, format!("`{name}`: {m}")))
    }

    /// A value that must be present.
    pub fn need<T>(
        &self,
        name: &str,
        i: usize,
        f: impl FnOnce(Value) -> Result<Option<T>, String>,
    ) -> Result<T, V2Error> {
        self.with(name, i, f)?.ok_or_else(|| self.error(i, format!("`{name}` is null")))
    }

    pub fn error(&self, i: usize, message: impl Into<String>) -> V2Error {
        self.table.row_error(self.file_row(i), message)
    }
}

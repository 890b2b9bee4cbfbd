//! A framed connection over a blocking TCP stream: reads whole frames with a deadline, writes
//! frames from any thread.

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::frame::{self, Frame, FrameError};

/// Why a read failed.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Nothing complete arrived before the deadline.
    #[error("no frame within {0:?}")]
    Timeout(Duration),
    /// The peer closed the connection.
    #[error("connection closed by the peer")]
    Closed,
    /// The bytes are not a valid frame.
    #[error("malformed frame: {0}")]
    Malformed(#[from] FrameError),
    /// The socket failed.
    #[error("socket: {0}")]
    Io(std::io::Error),
}

/// The reading half: buffers bytes until a whole frame is there.
#[derive(Debug)]
pub struct FrameReader {
    stream: TcpStream,
    buf: Vec<u8>,
}

impl FrameReader {
    /// Wraps a stream (its read timeout is managed here).
    pub fn new(stream: TcpStream) -> Self {
        Self { stream, buf: Vec::with_capacity(1 << 16) }
    }

    /// Reads the next frame, waiting at most `timeout`.
    ///
    /// # Errors
    /// Timeout, peer closed, malformed bytes, socket error.
    pub fn read(&mut self, timeout: Duration) -> Result<Frame, ReadError> {
        let deadline = Instant::now() + timeout;
        let mut chunk = [0u8; 16 * 1024];
        loop {
            if let Some((f, n)) = frame::decode(&self.buf)? {
                self.buf.drain(..n);
                return Ok(f);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(ReadError::Timeout(timeout));
            }
            let left = (deadline - now).max(Duration::from_millis(1));
            self.stream.set_read_timeout(Some(left)).map_err(ReadError::Io)?;
            match self.stream.read(&mut chunk) {
                Ok(0) => return Err(ReadError::Closed),
                Ok(n) => self.buf.extend_from_slice(&chunk[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => {}
                Err(e) if matches!(e.kind(), ErrorKind::ConnectionReset | ErrorKind::ConnectionAborted | ErrorKind::BrokenPipe) => {
                    return Err(ReadError::Closed);
                }
                Err(e) => return Err(ReadError::Io(e)),
            }
        }
    }
}

/// The writing half, shareable between threads.
#[derive(Debug, Clone)]
pub struct FrameWriter {
    stream: Arc<Mutex<TcpStream>>,
}

impl FrameWriter {
    /// Wraps a stream (a clone of the reader's).
    pub fn new(stream: TcpStream) -> Self {
        let _ = stream.set_nodelay(true);
        let _ = stream.set_write_timeout(Some(Duration::from_secs(2)));
        Self { stream: Arc::new(Mutex::new(stream)) }
    }

    /// Writes one frame.
    ///
    /// # Errors
    /// The socket failed (peer gone, write timed out), or the frame cannot be encoded (values
    /// that make up no frame: nothing is sent).
    pub fn send(&self, f: &Frame) -> std::io::Result<()> {
        self.send_raw(&f.encode().map_err(std::io::Error::other)?)
    }

    /// Writes raw bytes (fault injection and version tests).
    ///
    /// # Errors
    /// The socket failed.
    pub fn send_raw(&self, bytes: &[u8]) -> std::io::Result<()> {
        let mut s = self.stream.lock().unwrap_or_else(|e| e.into_inner());
        s.write_all(bytes)
    }

    /// Closes both directions.
    pub fn shutdown(&self) {
        let s = self.stream.lock().unwrap_or_else(|e| e.into_inner());
        let _ = s.shutdown(std::net::Shutdown::Both);
    }
}

/// Splits a stream into its framed halves.
///
/// # Errors
/// The stream cannot be cloned.
pub fn split(stream: TcpStream) -> std::io::Result<(FrameReader, FrameWriter)> {
    let w = stream.try_clone()?;
    Ok((FrameReader::new(stream), FrameWriter::new(w)))
}

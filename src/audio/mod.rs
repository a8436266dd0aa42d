//! Music decoding: WAV (8/16/24/32-bit integer and float PCM), FLAC, OGG/Vorbis and MP3 into mono
//! `f32` PCM, any channel count mixed down to one, by `symphonia`.
//!
//! [`decode_file`] reads a path, [`decode_bytes`] a buffer in memory and [`decode_reader`] any
//! seekable reader; all three give the same [`Pcm`] or a [`DecodeError`] that names the file and what
//! is wrong with it (missing, not audio, an unsupported codec, truncated, empty, malformed).
//! [`decode_file_to`] hands the same samples to a sink a packet at a time instead, so that a song
//! can be analysed while it decodes without its PCM ever being held whole.

use std::fmt;
use std::io::{Cursor, Read, Seek};
use std::path::Path;

use symphonia::core::audio::{AudioBuffer, AudioBufferRef, Signal};
use symphonia::core::codecs::{CodecParameters, DecoderOptions, CODEC_TYPE_NULL};
use symphonia::core::conv::FromSample;
use symphonia::core::errors::Error as SymError;
use symphonia::core::formats::{FormatOptions, FormatReader};
use symphonia::core::io::{MediaSource, MediaSourceStream, ReadOnlySource};
use symphonia::core::meta::MetadataOptions;
use symphonia::core::probe::Hint;
use symphonia::core::sample::Sample;

/// Mono PCM audio.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pcm {
    /// Samples in [-1, 1], channels mixed down to one.
    pub samples: Vec<f32>,
    /// Samples per second.
    pub sample_rate: u32,
}

impl Pcm {
    /// Length in seconds.
    pub fn duration_s(&self) -> f64 {
        if self.sample_rate == 0 {
            0.0
        } else {
            self.samples.len() as f64 / self.sample_rate as f64
        }
    }
}

/// The lowest sample rate the decoder accepts, in Hz.
pub const MIN_SAMPLE_RATE: u32 = 8_000;
/// The highest sample rate the decoder accepts, in Hz.
pub const MAX_SAMPLE_RATE: u32 = 192_000;

/// Why a song could not be decoded. Every variant names the file (`file`: its path, or the label
/// given to [`decode_bytes`]/[`decode_reader`]). None of them is worth retrying: the file itself has
/// to change.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The file could not be opened or read (missing, a directory, no permission).
    #[error("{file}: cannot read the file: {cause}")]
    Io { file: String, cause: std::io::Error },
    /// The file holds no bytes at all.
    #[error("{file}: the file is empty (0 bytes), expected WAV, FLAC, OGG/Vorbis or MP3 audio")]
    EmptyFile { file: String },
    /// No container format recognised: not audio, or a format we do not read.
    #[error("{file}: not a recognised audio file (expected WAV, FLAC, OGG/Vorbis or MP3)")]
    UnknownFormat { file: String },
    /// The container holds no audio track we can decode.
    #[error("{file}: the container holds no decodable audio track ({detail})")]
    NoAudioTrack { file: String, detail: String },
    /// The track uses a codec or codec feature we do not decode.
    #[error("{file}: unsupported audio codec: {detail}")]
    UnsupportedCodec { file: String, detail: String },
    /// The sample rate is missing or outside what we accept.
    #[error(
        "{file}: sample rate {sample_rate} Hz is outside the supported {MIN_SAMPLE_RATE}..={MAX_SAMPLE_RATE} Hz"
    )]
    BadSampleRate { file: String, sample_rate: u32 },
    /// The stream is damaged at some point.
    #[error("{file}: malformed audio data at {at_s:.3} s: {detail}")]
    Malformed {
        file: String,
        at_s: f64,
        detail: String,
    },
    /// The file ends before the length its header announces.
    #[error(
        "{file}: truncated: the header announces {expected_frames} sample frames but the file ends after {decoded_frames}"
    )]
    Truncated {
        file: String,
        expected_frames: u64,
        decoded_frames: u64,
    },
    /// An OGG stream that stops without its end-of-stream page: the file was cut short.
    #[error("{file}: truncated: the OGG stream {detail}")]
    TruncatedOgg { file: String, detail: &'static str },
    /// The stream decodes to zero samples.
    #[error("{file}: the file contains no audio samples (zero-length audio)")]
    NoSamples { file: String },
}

/// Decodes a song file into mono PCM. The extension (if any) is only a hint; the content decides.
pub fn decode_file(path: &Path) -> Result<Pcm, DecodeError> {
    let (file, ext, label) = open_file(path)?;
    decode_source(file, ext, &label, None).map(Packets::into_pcm)
}

/// What [`decode_file_to`] decoded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decoded {
    /// Samples per second.
    pub sample_rate: u32,
    /// Mono samples handed to the sink.
    pub samples: u64,
}

/// Decodes a song file as [`decode_file`] does, handing the mono samples to `sink` as they are
/// decoded, a packet at a time: `sink(sample_rate, samples)`, with the same sample rate (already
/// checked to be in [`MIN_SAMPLE_RATE`]..=[`MAX_SAMPLE_RATE`]) every time. Together the pieces are
/// exactly [`decode_file`]'s samples. The checks of the whole stream (truncation, no samples) come
/// at the end, so an error may follow samples already handed over.
pub fn decode_file_to(
    path: &Path,
    sink: &mut dyn FnMut(u32, &[f32]),
) -> Result<Decoded, DecodeError> {
    let (file, ext, label) = open_file(path)?;
    let out = decode_source(file, ext, &label, Some(sink))?;
    Ok(Decoded {
        sample_rate: out.sample_rate,
        samples: out.frames,
    })
}

/// What decoding a packet at a time hands the samples to: `sink(sample_rate, samples)`.
type Sink<'a> = &'a mut dyn FnMut(u32, &[f32]);

/// A file opened for decoding: the file, its extension (a hint) and its name for errors.
type Opened<'a> = (Box<dyn MediaSource>, Option<&'a str>, String);

/// Opens `path` for decoding.
fn open_file(path: &Path) -> Result<Opened<'_>, DecodeError> {
    let file_label = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|cause| DecodeError::Io {
        file: file_label.clone(),
        cause,
    })?;
    let meta = file.metadata().map_err(|cause| DecodeError::Io {
        file: file_label.clone(),
        cause,
    })?;
    if meta.is_dir() {
        return Err(DecodeError::Io {
            file: file_label,
            cause: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "it is a directory, expected an audio file",
            ),
        });
    }
    if meta.len() == 0 {
        return Err(DecodeError::EmptyFile { file: file_label });
    }
    let ext = path.extension().and_then(|e| e.to_str());
    Ok((Box::new(file), ext, file_label))
}

/// Decodes a song held in memory. `ext` is an optional file-extension hint (`"wav"`, `"ogg"`, ...);
/// `label` names the data in error messages.
pub fn decode_bytes(bytes: Vec<u8>, ext: Option<&str>, label: &str) -> Result<Pcm, DecodeError> {
    if bytes.is_empty() {
        return Err(DecodeError::EmptyFile {
            file: label.to_string(),
        });
    }
    decode_source(Box::new(Cursor::new(bytes)), ext, label, None).map(Packets::into_pcm)
}

/// Decodes a song from any seekable reader (see [`decode_bytes`] for `ext` and `label`).
pub fn decode_reader<R: Read + Seek + Send + Sync + 'static>(
    reader: R,
    ext: Option<&str>,
    label: &str,
) -> Result<Pcm, DecodeError> {
    decode_source(Box::new(SeekableReader(reader)), ext, label, None).map(Packets::into_pcm)
}

/// Decodes a song from a reader that cannot seek (a pipe). Formats that need to seek to find their
/// length (OGG) still decode, from the start to the end.
pub fn decode_stream<R: Read + Send + Sync + 'static>(
    reader: R,
    ext: Option<&str>,
    label: &str,
) -> Result<Pcm, DecodeError> {
    decode_source(Box::new(ReadOnlySource::new(reader)), ext, label, None).map(Packets::into_pcm)
}

/// A `Read + Seek` adapter that tells symphonia it may seek.
struct SeekableReader<R>(R);

impl<R: Read> Read for SeekableReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.0.read(buf)
    }
}

impl<R: Seek> Seek for SeekableReader<R> {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.0.seek(pos)
    }
}

impl<R: Read + Seek + Send + Sync> MediaSource for SeekableReader<R> {
    fn is_seekable(&self) -> bool {
        true
    }
    fn byte_len(&self) -> Option<u64> {
        None
    }
}

/// How many consecutive undecodable packets we skip (as players do for a damaged MP3 frame)
/// before calling the stream malformed.
const MAX_BAD_PACKETS_IN_A_ROW: usize = 8;

/// Decodes `source`, keeping the samples, or, with a `sink`, handing them to it packet by packet.
fn decode_source(
    source: Box<dyn MediaSource>,
    ext: Option<&str>,
    file: &str,
    sink: Option<Sink<'_>>,
) -> Result<Packets, DecodeError> {
    // The third-party decoders are meant never to panic, but symphonia 0.5 has been seen to on
    // damaged headers (see below): a panic there is a malformed file, not the end of the daemon.
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        decode_source_unguarded(source, ext, file, sink)
    }))
    .unwrap_or_else(|panic| {
        let detail = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "the decoder failed".into());
        Err(DecodeError::Malformed {
            file: file.to_string(),
            at_s: 0.0,
            detail,
        })
    })
}

/// Decodes `source` step by step: the checks of its first and last bytes, the container probe,
/// the choice of track, the packets, then the checks of what came out.
fn decode_source_unguarded(
    mut source: Box<dyn MediaSource>,
    ext: Option<&str>,
    file: &str,
    sink: Option<Sink<'_>>,
) -> Result<Packets, DecodeError> {
    if source.is_seekable() {
        check_ends(&mut source, file)?;
    }
    let mut format = probe(source, ext, file)?;
    let mut track = open_track(&*format, file)?;
    let decoded = decode_packets(&mut *format, &mut track, file, sink)?;
    check_decoded(&decoded, &track, file)?;
    Ok(decoded)
}

/// What symphonia cannot be trusted to catch in a seekable source: an OGG file cut short, and a
/// WAV whose `fmt ` chunk says 0 Hz. Leaves `source` at its start.
fn check_ends(source: &mut Box<dyn MediaSource>, file: &str) -> Result<(), DecodeError> {
    let io = |cause| DecodeError::Io {
        file: file.to_string(),
        cause,
    };
    if let Some(detail) = ogg_cut_short(source).map_err(io)? {
        return Err(DecodeError::TruncatedOgg {
            file: file.to_string(),
            detail,
        });
    }
    // symphonia 0.5 panics on a WAV whose `fmt ` chunk says 0 Hz (found by fuzz/audio_decode).
    let mut head = [0u8; 4096];
    let got = read_up_to(source, &mut head).map_err(io)?;
    source.seek(std::io::SeekFrom::Start(0)).map_err(io)?;
    if wav_fmt_sample_rate(&head[..got]) == Some(0) {
        return Err(DecodeError::BadSampleRate {
            file: file.to_string(),
            sample_rate: 0,
        });
    }
    Ok(())
}

/// Finds the container format of `source` (`ext` is a hint) and opens its reader.
fn probe(
    source: Box<dyn MediaSource>,
    ext: Option<&str>,
    file: &str,
) -> Result<Box<dyn FormatReader>, DecodeError> {
    let mss = MediaSourceStream::new(source, Default::default());
    let mut hint = Hint::new();
    if let Some(ext) = ext {
        hint.with_extension(ext);
    }
    let probed = symphonia::default::get_probe()
        .format(
            &hint,
            mss,
            &FormatOptions::default(),
            &MetadataOptions::default(),
        )
        .map_err(|e| match e {
            SymError::IoError(cause) if cause.kind() != std::io::ErrorKind::UnexpectedEof => {
                DecodeError::Io {
                    file: file.to_string(),
                    cause,
                }
            }
            SymError::Unsupported(_) | SymError::IoError(_) => DecodeError::UnknownFormat {
                file: file.to_string(),
            },
            other => DecodeError::Malformed {
                file: file.to_string(),
                at_s: 0.0,
                detail: other.to_string(),
            },
        })?;
    Ok(probed.format)
}

/// The track decoded: the first with a known codec, and a decoder for it.
struct Track {
    id: u32,
    params: CodecParameters,
    decoder: Box<dyn symphonia::core::codecs::Decoder>,
}

/// Chooses the first track with a known codec and makes its decoder.
fn open_track(format: &dyn FormatReader, file: &str) -> Result<Track, DecodeError> {
    let track = format
        .tracks()
        .iter()
        .find(|t| t.codec_params.codec != CODEC_TYPE_NULL)
        .ok_or_else(|| DecodeError::NoAudioTrack {
            file: file.to_string(),
            detail: "no track with a known codec".into(),
        })?;
    let params = track.codec_params.clone();
    let decoder = symphonia::default::get_codecs()
        .make(&params, &DecoderOptions::default())
        .map_err(|e| DecodeError::UnsupportedCodec {
            file: file.to_string(),
            detail: e.to_string(),
        })?;
    Ok(Track {
        id: track.id,
        params,
        decoder,
    })
}

/// The mono samples of a track as decoded (finite, in [-1, 1]), before they are checked.
struct Packets {
    /// All of them; with a sink, none (they went to the sink).
    samples: Vec<f32>,
    /// How many were decoded.
    frames: u64,
    /// From the codec parameters, or else from the first decoded packet; 0 if neither says.
    sample_rate: u32,
    /// The most frames one packet decoded to.
    largest_packet: u64,
}

impl Packets {
    /// How far the decoding got, in seconds (0 while the sample rate is unknown).
    fn at_s(&self) -> f64 {
        if self.sample_rate == 0 {
            0.0
        } else {
            self.frames as f64 / self.sample_rate as f64
        }
    }

    fn into_pcm(self) -> Pcm {
        Pcm {
            samples: self.samples,
            sample_rate: self.sample_rate,
        }
    }
}

/// Decodes every packet of `track`, mixes it down and clamps it (see [`clamp_samples`]), keeping
/// the samples or handing every packet's to `sink`, skipping up to [`MAX_BAD_PACKETS_IN_A_ROW`]
/// undecodable packets in a row; a chained OGG stream or the end of the input ends the track. A
/// sample rate outside [`MIN_SAMPLE_RATE`]..=[`MAX_SAMPLE_RATE`] is refused at the first packet.
fn decode_packets(
    format: &mut dyn FormatReader,
    track: &mut Track,
    file: &str,
    mut sink: Option<Sink<'_>>,
) -> Result<Packets, DecodeError> {
    let keep = if sink.is_some() {
        0
    } else {
        track.params.n_frames.unwrap_or(0).min(1 << 28) as usize
    };
    let mut out = Packets {
        samples: Vec::with_capacity(keep),
        frames: 0,
        sample_rate: track.params.sample_rate.unwrap_or(0),
        largest_packet: 0,
    };
    let mut bad_in_a_row = 0usize;
    let malformed = |out: &Packets, detail: String| DecodeError::Malformed {
        file: file.to_string(),
        at_s: out.at_s(),
        detail,
    };
    loop {
        let packet = match format.next_packet() {
            Ok(p) => p,
            Err(SymError::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            // A chained stream (a new logical OGG stream) ends what we decode.
            Err(SymError::ResetRequired) => break,
            Err(SymError::IoError(cause)) => {
                return Err(DecodeError::Io {
                    file: file.to_string(),
                    cause,
                })
            }
            Err(e) => return Err(malformed(&out, e.to_string())),
        };
        if packet.track_id() != track.id {
            continue;
        }
        match track.decoder.decode(&packet) {
            Ok(buf) => {
                bad_in_a_row = 0;
                let spec = *buf.spec();
                if out.sample_rate == 0 {
                    out.sample_rate = spec.rate;
                }
                if !(MIN_SAMPLE_RATE..=MAX_SAMPLE_RATE).contains(&out.sample_rate) {
                    return Err(DecodeError::BadSampleRate {
                        file: file.to_string(),
                        sample_rate: out.sample_rate,
                    });
                }
                out.largest_packet = out.largest_packet.max(buf.frames() as u64);
                let from = out.samples.len();
                mix_down(&buf, &mut out.samples);
                clamp_samples(&mut out.samples[from..]);
                out.frames += (out.samples.len() - from) as u64;
                if let Some(sink) = sink.as_mut() {
                    if !out.samples.is_empty() {
                        sink(out.sample_rate, &out.samples);
                    }
                    out.samples.clear();
                }
            }
            Err(SymError::DecodeError(detail)) => {
                bad_in_a_row += 1;
                if bad_in_a_row > MAX_BAD_PACKETS_IN_A_ROW {
                    return Err(malformed(&out, detail.to_string()));
                }
            }
            Err(SymError::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(SymError::Unsupported(detail)) => {
                return Err(DecodeError::UnsupportedCodec {
                    file: file.to_string(),
                    detail: detail.to_string(),
                })
            }
            Err(e) => return Err(malformed(&out, e.to_string())),
        }
    }
    Ok(out)
}

/// Refuses what decoded to a sample rate outside [`MIN_SAMPLE_RATE`]..=[`MAX_SAMPLE_RATE`], to
/// fewer frames than the header announces, or to nothing.
fn check_decoded(decoded: &Packets, track: &Track, file: &str) -> Result<(), DecodeError> {
    let sample_rate = decoded.sample_rate;
    if !(MIN_SAMPLE_RATE..=MAX_SAMPLE_RATE).contains(&sample_rate) {
        return Err(DecodeError::BadSampleRate {
            file: file.to_string(),
            sample_rate,
        });
    }
    let decoded_frames = decoded.frames;
    if let Some(expected) = track.params.n_frames {
        // PCM is exact; a lossy codec may come up short by its encoder delay or one packet.
        let tolerance = if is_pcm_codec(track.params.codec) {
            0
        } else {
            2 * decoded.largest_packet.max(4096)
        };
        if decoded_frames + tolerance < expected {
            return Err(DecodeError::Truncated {
                file: file.to_string(),
                expected_frames: expected,
                decoded_frames,
            });
        }
    }
    if decoded.frames == 0 {
        return Err(DecodeError::NoSamples {
            file: file.to_string(),
        });
    }
    Ok(())
}

/// Float formats can carry NaN or values past full scale; `Pcm` promises finite samples in
/// [-1, 1]: NaN and infinities become 0, the rest is clamped.
fn clamp_samples(samples: &mut [f32]) {
    for x in samples {
        *x = if x.is_finite() {
            x.clamp(-1.0, 1.0)
        } else {
            0.0
        };
    }
}

/// For an OGG file (one starting with the `OggS` capture pattern), whether it ends cleanly: its
/// last page must be complete and carry the end-of-stream flag. Decoders stop quietly at the cut,
/// so this is how a truncated OGG file is told from a short song. Leaves `src` at its start.
fn ogg_cut_short(src: &mut Box<dyn MediaSource>) -> std::io::Result<Option<&'static str>> {
    use std::io::SeekFrom;
    let mut magic = [0u8; 4];
    let got = read_up_to(src, &mut magic)?;
    if got < 4 || &magic != b"OggS" {
        src.seek(SeekFrom::Start(0))?;
        return Ok(None);
    }
    let len = src.seek(SeekFrom::End(0))?;
    // A page is at most 27 + 255 + 255 * 255 bytes.
    let tail_len = len.min(27 + 255 + 255 * 255);
    src.seek(SeekFrom::Start(len - tail_len))?;
    let mut tail = vec![0u8; tail_len as usize];
    let got = read_up_to(src, &mut tail)?;
    tail.truncate(got);
    src.seek(SeekFrom::Start(0))?;
    Ok(last_ogg_page_problem(&tail))
}

/// The sample rate in the `fmt ` chunk of a RIFF/WAVE file in `head`, when it is there. The RIFF
/// header is looked for anywhere in `head`, as symphonia's probe scans for it past leading junk.
fn wav_fmt_sample_rate(head: &[u8]) -> Option<u32> {
    (0..head.len().saturating_sub(11))
        .filter(|&i| &head[i..i + 4] == b"RIFF" && &head[i + 8..i + 12] == b"WAVE")
        .find_map(|i| riff_fmt_sample_rate(&head[i..]))
}

/// [`wav_fmt_sample_rate`] for a RIFF/WAVE header at the start of `head`.
fn riff_fmt_sample_rate(head: &[u8]) -> Option<u32> {
    let mut at = 12usize;
    while at + 8 <= head.len() {
        let size = u32::from_le_bytes(head[at + 4..at + 8].try_into().ok()?) as usize;
        if &head[at..at + 4] == b"fmt " {
            let rate = head.get(at + 12..at + 16)?;
            return Some(u32::from_le_bytes(rate.try_into().ok()?));
        }
        at = at.checked_add(8 + size + (size & 1))?;
    }
    None
}

/// What is wrong with the end of an OGG stream whose last bytes are `tail`, if anything.
fn last_ogg_page_problem(tail: &[u8]) -> Option<&'static str> {
    // The last page is the one whose header, segment table and body end exactly at the end.
    let mut saw_a_page = false;
    for at in (0..tail.len().saturating_sub(26)).rev() {
        let h = &tail[at..];
        if &h[..4] != b"OggS" || h[4] != 0 {
            continue;
        }
        saw_a_page = true;
        let n_seg = h[26] as usize;
        if h.len() < 27 + n_seg {
            continue;
        }
        let body: usize = h[27..27 + n_seg].iter().map(|&b| b as usize).sum();
        if 27 + n_seg + body == h.len() {
            return if h[5] & 0x04 == 0 {
                Some("ends without its end-of-stream page (the file is cut short)")
            } else {
                None
            };
        }
    }
    if saw_a_page {
        Some("ends in the middle of a page (the file is cut short)")
    } else {
        None
    }
}

fn read_up_to(src: &mut Box<dyn MediaSource>, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match src.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

fn is_pcm_codec(codec: symphonia::core::codecs::CodecType) -> bool {
    use symphonia::core::codecs::*;
    [
        CODEC_TYPE_PCM_S8,
        CODEC_TYPE_PCM_U8,
        CODEC_TYPE_PCM_S16LE,
        CODEC_TYPE_PCM_S16BE,
        CODEC_TYPE_PCM_U16LE,
        CODEC_TYPE_PCM_U16BE,
        CODEC_TYPE_PCM_S24LE,
        CODEC_TYPE_PCM_S24BE,
        CODEC_TYPE_PCM_U24LE,
        CODEC_TYPE_PCM_U24BE,
        CODEC_TYPE_PCM_S32LE,
        CODEC_TYPE_PCM_S32BE,
        CODEC_TYPE_PCM_U32LE,
        CODEC_TYPE_PCM_U32BE,
        CODEC_TYPE_PCM_F32LE,
        CODEC_TYPE_PCM_F32BE,
        CODEC_TYPE_PCM_F64LE,
        CODEC_TYPE_PCM_F64BE,
        CODEC_TYPE_PCM_ALAW,
        CODEC_TYPE_PCM_MULAW,
        CODEC_TYPE_FLAC,
    ]
    .contains(&codec)
}

/// Appends the mean of all channels of `buf` to `out`.
fn mix_down(buf: &AudioBufferRef<'_>, out: &mut Vec<f32>) {
    match buf {
        AudioBufferRef::U8(b) => mix_planes(b, out),
        AudioBufferRef::U16(b) => mix_planes(b, out),
        AudioBufferRef::U24(b) => mix_planes(b, out),
        AudioBufferRef::U32(b) => mix_planes(b, out),
        AudioBufferRef::S8(b) => mix_planes(b, out),
        AudioBufferRef::S16(b) => mix_planes(b, out),
        AudioBufferRef::S24(b) => mix_planes(b, out),
        AudioBufferRef::S32(b) => mix_planes(b, out),
        AudioBufferRef::F32(b) => mix_planes(b, out),
        AudioBufferRef::F64(b) => mix_planes(b, out),
    }
}

fn mix_planes<S: Sample>(buf: &AudioBuffer<S>, out: &mut Vec<f32>)
where
    f32: FromSample<S>,
{
    let channels = buf.spec().channels.count();
    let frames = buf.frames();
    let start = out.len();
    out.extend(buf.chan(0).iter().map(|&s| f32::from_sample(s)));
    if channels > 1 {
        for c in 1..channels {
            for (o, &s) in out[start..].iter_mut().zip(buf.chan(c)) {
                *o += f32::from_sample(s);
            }
        }
        let scale = 1.0 / channels as f32;
        for o in &mut out[start..start + frames] {
            *o *= scale;
        }
    }
}

impl fmt::Display for Pcm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:.3} s of mono audio at {} Hz",
            self.duration_s(),
            self.sample_rate
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wav_bytes(spec: hound::WavSpec, frames: usize, f: impl Fn(usize, u16) -> f64) -> Vec<u8> {
        let mut cur = Cursor::new(Vec::new());
        {
            let mut w = hound::WavWriter::new(&mut cur, spec).unwrap();
            for i in 0..frames {
                for c in 0..spec.channels {
                    let v = f(i, c);
                    match (spec.sample_format, spec.bits_per_sample) {
                        (hound::SampleFormat::Float, _) => w.write_sample(v as f32).unwrap(),
                        (hound::SampleFormat::Int, 8) => {
                            w.write_sample((v * 127.0).round() as i8).unwrap()
                        }
                        (hound::SampleFormat::Int, 16) => {
                            w.write_sample((v * 32767.0).round() as i16).unwrap()
                        }
                        (hound::SampleFormat::Int, 24) => {
                            w.write_sample((v * 8_388_607.0).round() as i32).unwrap()
                        }
                        (hound::SampleFormat::Int, _) => w
                            .write_sample((v * 2_147_483_647.0).round() as i32)
                            .unwrap(),
                    }
                }
            }
            w.finalize().unwrap();
        }
        cur.into_inner()
    }

    fn spec(channels: u16, rate: u32, bits: u16, float: bool) -> hound::WavSpec {
        hound::WavSpec {
            channels,
            sample_rate: rate,
            bits_per_sample: bits,
            sample_format: if float {
                hound::SampleFormat::Float
            } else {
                hound::SampleFormat::Int
            },
        }
    }

    /// `bytes` decoded with and without a `.wav` hint give `BadSampleRate` 0, not a panic.
    fn assert_zero_rate_refused(bytes: &[u8], name: &str) {
        for ext in [None, Some("wav")] {
            let e = decode_bytes(bytes.to_vec(), ext, name).unwrap_err();
            assert!(
                matches!(e, DecodeError::BadSampleRate { sample_rate: 0, .. }),
                "{e}"
            );
        }
    }

    #[test]
    fn wav_with_zero_sample_rate_after_leading_junk_is_an_error_not_a_panic() {
        // fuzz/audio_decode: two bytes before "RIFF", which symphonia's probe skips, then a 0 Hz
        // `fmt ` chunk; symphonia panicked on it.
        let mut bytes = b"[$RIFF".to_vec();
        bytes.extend_from_slice(&[0x64, 0x06, 0x00, 0x00]);
        bytes.extend_from_slice(b"WAVEfmt ");
        bytes.extend_from_slice(&[
            0x10, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x6e,
            0x00, 0x00, 0x02, 0x02, 0x10, 0x00,
        ]);
        bytes.extend_from_slice(b"data");
        bytes.extend_from_slice(&[0x40, 0x06, 0x00, 0x00]);
        bytes.resize(187, 0x48);
        assert_zero_rate_refused(&bytes, "junk.wav");
    }

    #[test]
    fn wav_with_zero_sample_rate_is_an_error_not_a_panic() {
        // fuzz/audio_decode: symphonia panicked on this `fmt ` chunk (0 Hz), header then silence.
        let mut bytes = vec![
            0x52, 0x49, 0x46, 0x46, 0xd2, 0xa7, 0x22, 0x00, 0x57, 0x41, 0x56, 0x45, 0x66, 0x6d,
            0x74, 0x20, 0x10, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00,
            0x00, 0x00, 0x01, 0xdb, 0x02, 0x00, 0x10, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
            0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
        ];
        bytes.resize(542, 0);
        assert_zero_rate_refused(&bytes, "zero.wav");
        // From a pipe (no seeking, so no header check first): the decoder's panic is caught and
        // reported as a malformed file.
        let e = decode_stream(std::io::Cursor::new(bytes), Some("wav"), "pipe.wav").unwrap_err();
        assert!(
            matches!(
                e,
                DecodeError::Malformed { .. } | DecodeError::BadSampleRate { .. }
            ),
            "{e}"
        );
        assert!(e.to_string().starts_with("pipe.wav: "), "{e}");
    }
    #[test]
    fn every_wav_sample_format_decodes_to_the_same_ramp() {
        for (bits, float) in [
            (8, false),
            (16, false),
            (24, false),
            (32, false),
            (32, true),
        ] {
            let bytes = wav_bytes(spec(1, 8000, bits, float), 800, |i, _| {
                (i as f64 / 800.0) - 0.5
            });
            let pcm = decode_bytes(bytes, Some("wav"), "ramp.wav").unwrap();
            assert_eq!(pcm.sample_rate, 8000);
            assert_eq!(pcm.samples.len(), 800, "{bits}-bit float={float}");
            let tol = if bits == 8 { 0.02 } else { 1e-3 };
            for (i, s) in pcm.samples.iter().enumerate() {
                let want = (i as f32 / 800.0) - 0.5;
                assert!(
                    (s - want).abs() < tol,
                    "{bits}-bit float={float}: sample {i} is {s}, want {want}"
                );
            }
        }
    }

    #[test]
    fn channels_are_averaged() {
        // Left +0.5, right -0.25, third channel 0.25: the mean is 1/6.
        let bytes = wav_bytes(spec(3, 48_000, 16, false), 480, |_, c| {
            [0.5, -0.25, 0.25][c as usize]
        });
        let pcm = decode_bytes(bytes, None, "three.wav").unwrap();
        assert_eq!(pcm.sample_rate, 48_000);
        assert_eq!(pcm.samples.len(), 480);
        assert!(pcm.samples.iter().all(|s| (s - 1.0 / 6.0).abs() < 1e-3));
    }

    #[test]
    fn sample_rates_from_8k_to_192k_decode_and_others_are_rejected() {
        for rate in [8_000, 11_025, 44_100, 96_000, 192_000] {
            let pcm = decode_bytes(
                wav_bytes(spec(2, rate, 16, false), 100, |_, _| 0.1),
                None,
                "r.wav",
            )
            .unwrap();
            assert_eq!(pcm.sample_rate, rate);
        }
        let err = decode_bytes(
            wav_bytes(spec(1, 4_000, 16, false), 100, |_, _| 0.1),
            None,
            "low.wav",
        )
        .unwrap_err();
        assert!(
            matches!(
                err,
                DecodeError::BadSampleRate {
                    sample_rate: 4_000,
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("low.wav"));
    }

    #[test]
    fn truncated_wav_is_an_error_naming_the_lengths() {
        let mut bytes = wav_bytes(spec(1, 8000, 16, false), 8000, |i, _| {
            (i as f64 * 0.01).sin()
        });
        bytes.truncate(bytes.len() / 2);
        let err = decode_bytes(bytes, Some("wav"), "cut.wav").unwrap_err();
        match &err {
            DecodeError::Truncated {
                expected_frames,
                decoded_frames,
                ..
            } => {
                assert_eq!(*expected_frames, 8000);
                assert!(*decoded_frames < 4000);
            }
            other => panic!("expected Truncated, got {other}"),
        }
        assert!(err.to_string().starts_with("cut.wav: truncated"), "{err}");
    }

    #[test]
    fn ogg_ends_are_checked() {
        // A last page: header (27 bytes, 2 segments), the segment table, 300 bytes of body.
        let page = |flags: u8| {
            let mut p = b"OggS".to_vec();
            p.push(0);
            p.push(flags);
            p.extend([0u8; 20]);
            p.push(2);
            p.extend([255u8, 45]);
            p.extend(vec![7u8; 300]);
            p
        };
        let mut good = vec![1u8; 1000];
        good.extend(page(0x04));
        assert_eq!(last_ogg_page_problem(&good), None);
        let mut no_eos = vec![1u8; 1000];
        no_eos.extend(page(0x00));
        assert!(last_ogg_page_problem(&no_eos)
            .unwrap()
            .contains("end-of-stream"));
        let mut cut = good.clone();
        cut.truncate(cut.len() - 10);
        assert!(last_ogg_page_problem(&cut)
            .unwrap()
            .contains("middle of a page"));
        let mut src: Box<dyn MediaSource> = Box::new(Cursor::new(cut));
        assert!(
            ogg_cut_short(&mut src).unwrap().is_none(),
            "not an OGG file: it does not start with OggS"
        );
        let mut cut_ogg = page(0x02);
        cut_ogg.extend(page(0x00));
        let err = decode_bytes(cut_ogg, Some("ogg"), "cut.ogg").unwrap_err();
        assert!(matches!(err, DecodeError::TruncatedOgg { .. }), "{err}");
    }

    #[test]
    fn zero_length_audio_is_an_error() {
        let bytes = wav_bytes(spec(1, 8000, 16, false), 0, |_, _| 0.0);
        let err = decode_bytes(bytes, Some("wav"), "nothing.wav").unwrap_err();
        assert!(matches!(err, DecodeError::NoSamples { .. }), "{err}");
    }

    #[test]
    fn text_and_empty_input_are_errors() {
        let err = decode_bytes(
            b"hello, this is not a song\n".repeat(100),
            Some("txt"),
            "notes.txt",
        )
        .unwrap_err();
        assert!(matches!(err, DecodeError::UnknownFormat { .. }), "{err}");
        assert!(
            err.to_string()
                .contains("notes.txt: not a recognised audio file"),
            "{err}"
        );
        let err = decode_bytes(Vec::new(), Some("wav"), "empty.wav").unwrap_err();
        assert!(matches!(err, DecodeError::EmptyFile { .. }), "{err}");
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = decode_file(Path::new("/nonexistent/dir/song.ogg")).unwrap_err();
        assert!(matches!(err, DecodeError::Io { .. }), "{err}");
        assert!(
            err.to_string().contains("/nonexistent/dir/song.ogg"),
            "{err}"
        );
    }

    #[test]
    fn reader_and_bytes_agree() {
        let bytes = wav_bytes(spec(2, 22_050, 24, false), 1000, |i, c| {
            ((i + c as usize) as f64 * 0.003).sin() * 0.7
        });
        let a = decode_bytes(bytes.clone(), None, "a").unwrap();
        let b = decode_reader(Cursor::new(bytes.clone()), None, "b").unwrap();
        let c = decode_stream(Cursor::new(bytes), None, "c").unwrap();
        assert_eq!(a, b);
        assert_eq!(a, c);
    }

    /// A FLAC file with verbatim subframes (the simplest valid encoding), 16-bit, for the decoder.
    fn flac_bytes(rate: u32, channels: u8, frames: &[Vec<i16>]) -> Vec<u8> {
        fn crc8(data: &[u8]) -> u8 {
            data.iter().fold(0u8, |mut c, &b| {
                c ^= b;
                for _ in 0..8 {
                    c = if c & 0x80 != 0 {
                        (c << 1) ^ 0x07
                    } else {
                        c << 1
                    };
                }
                c
            })
        }
        fn crc16(data: &[u8]) -> u16 {
            data.iter().fold(0u16, |mut c, &b| {
                c ^= (b as u16) << 8;
                for _ in 0..8 {
                    c = if c & 0x8000 != 0 {
                        (c << 1) ^ 0x8005
                    } else {
                        c << 1
                    };
                }
                c
            })
        }
        let block = 1024usize;
        let total = frames.len();
        let mut out = b"fLaC".to_vec();
        out.extend([0x80, 0, 0, 34]); // last metadata block, STREAMINFO, 34 bytes
        out.extend((block as u16).to_be_bytes());
        out.extend((block as u16).to_be_bytes());
        out.extend([0u8; 6]); // frame sizes unknown
                              // sample rate (20 bits), channels - 1 (3), bits - 1 (5), total samples (36)
        let packed: u64 =
            ((rate as u64) << 44) | (((channels - 1) as u64) << 41) | (15u64 << 36) | total as u64;
        out.extend(packed.to_be_bytes());
        out.extend([0u8; 16]); // MD5 not computed
        for (n, chunk) in frames.chunks(block).enumerate() {
            assert!(n < 128, "frame numbers above 127 need longer UTF-8 coding");
            let mut f = vec![0xFF, 0xF8, 0x70, (((channels - 1) << 4) | 0b1000), n as u8];
            f.extend(((chunk.len() - 1) as u16).to_be_bytes());
            f.push(crc8(&f));
            for c in 0..channels as usize {
                f.push(0x02); // verbatim, no wasted bits
                for frame in chunk {
                    f.extend(frame[c].to_be_bytes());
                }
            }
            let crc = crc16(&f);
            f.extend(crc.to_be_bytes());
            out.extend(f);
        }
        out
    }

    #[test]
    fn flac_decodes_and_a_cut_flac_is_truncated() {
        let frames: Vec<Vec<i16>> = (0..5000)
            .map(|i| vec![(i * 6) as i16, -((i * 6) as i16)])
            .collect();
        let bytes = flac_bytes(44_100, 2, &frames);
        let mono: Vec<Vec<i16>> = frames.iter().map(|f| vec![f[0]]).collect();
        let pcm = decode_bytes(flac_bytes(44_100, 1, &mono), Some("flac"), "ramp.flac").unwrap();
        assert_eq!(pcm.sample_rate, 44_100);
        assert_eq!(pcm.samples.len(), 5000);
        assert!(
            (pcm.samples[4000] - 24_000.0 / 32_768.0).abs() < 1e-4,
            "{}",
            pcm.samples[4000]
        );
        // Left and right cancel in the mix.
        let pcm = decode_bytes(bytes.clone(), Some("flac"), "stereo.flac").unwrap();
        assert!(pcm.samples.iter().all(|s| s.abs() < 1e-6));
        let cut = bytes[..bytes.len() / 2].to_vec();
        let err = decode_bytes(cut, Some("flac"), "cut.flac").unwrap_err();
        assert!(
            matches!(
                err,
                DecodeError::Truncated {
                    expected_frames: 5000,
                    ..
                }
            ),
            "{err}"
        );
    }

    #[test]
    fn float_wav_with_nan_and_overs_is_made_finite_and_clamped() {
        let bytes = wav_bytes(spec(1, 8000, 32, true), 4, |i, _| {
            [f64::NAN, 3.0, -7.0, 0.25][i]
        });
        let pcm = decode_bytes(bytes, None, "hot.wav").unwrap();
        assert_eq!(pcm.samples, vec![0.0, 1.0, -1.0, 0.25]);
    }

    #[test]
    fn mp3_frames_decode() {
        // MPEG-1 Layer III, 128 kbit/s, 44.1 kHz, joint stereo, no CRC: 417-byte frames. All-zero
        // side information and main data is a valid frame of silence.
        let mut frame = vec![0xFF, 0xFB, 0x90, 0x40];
        frame.resize(417, 0);
        let bytes: Vec<u8> = frame.iter().copied().cycle().take(417 * 40).collect();
        let pcm = decode_bytes(bytes, Some("mp3"), "quiet.mp3").unwrap();
        assert_eq!(pcm.sample_rate, 44_100);
        let frames = pcm.samples.len();
        assert!(
            (1152 * 38..=1152 * 40).contains(&frames),
            "{frames} samples"
        );
        assert!(pcm.samples.iter().all(|s| *s == 0.0));
    }
}

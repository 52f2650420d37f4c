//! Copies GPU buffers and textures back to the host (tests, exports, health, frames).
//! Texture rows are padded to 256 bytes on the GPU side and unpadded here.

use crate::error::{Result, TidalError};
use crate::gpu::GpuContext;

/// Blocking read of the first `len` elements of `buffer`.
pub fn read_buffer<T: bytemuck::Pod>(ctx: &GpuContext, buffer: &wgpu::Buffer, len: usize) -> Result<Vec<T>> {
    let size = (len * std::mem::size_of::<T>()) as u64;
    if size == 0 {
        return Ok(Vec::new());
    }
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("tidal.readback"),
        size,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("tidal.readback") });
    enc.copy_buffer_to_buffer(buffer, 0, &staging, 0, size);
    ctx.queue.submit([enc.finish()]);
    with_mapped(ctx, &staging, |bytes| bytemuck::cast_slice::<u8, T>(bytes).to_vec())
}

/// Maps `buffer` for reading, waits, hands its bytes to `f` and unmaps it again.
pub fn with_mapped<T>(ctx: &GpuContext, buffer: &wgpu::Buffer, f: impl FnOnce(&[u8]) -> T) -> Result<T> {
    map_blocking(ctx, buffer)?;
    let out = {
        let view = buffer.slice(..).get_mapped_range().map_err(|e| TidalError::Device(format!("mapped range: {e}")))?;
        f(&view)
    };
    buffer.unmap();
    Ok(out)
}

/// Maps `buffer` for reading and waits until it is mapped.
pub fn map_blocking(ctx: &GpuContext, buffer: &wgpu::Buffer) -> Result<()> {
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    match rx.recv() {
        Ok(Ok(())) => Ok(()),
        Ok(Err(e)) => Err(TidalError::Device(format!("buffer map failed: {e}"))),
        Err(_) => Err(TidalError::Device("buffer map callback never ran".into())),
    }
}

/// Bytes per row of a texture copy: `width * bytes_per_pixel` rounded up to 256.
pub fn padded_bytes_per_row(width: u32, bytes_per_pixel: u32) -> u32 {
    let unpadded = width * bytes_per_pixel;
    unpadded.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// Removes the row padding of a mapped texture copy.
pub fn unpad_rows(data: &[u8], width: u32, height: u32, bytes_per_pixel: u32) -> Vec<u8> {
    let padded = padded_bytes_per_row(width, bytes_per_pixel) as usize;
    let row = (width * bytes_per_pixel) as usize;
    let mut out = Vec::with_capacity(row * height as usize);
    for y in 0..height as usize {
        out.extend_from_slice(&data[y * padded..y * padded + row]);
    }
    out
}

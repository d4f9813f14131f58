//! The rig re-render on a GPU through wgpu's Vulkan backend (feature `gpu`): the mesh and point passes of
//! [`crate::rewarp`] (stages 1 and 2, most of the work) drawn by the GPU, the rest on the CPU
//! with the very code of the CPU path, which stays the reference.
//!
//! Per target camera, four passes, each a z-buffered draw on near/z (`gpu.wgsl`): the target's
//! own camera's mesh, the other cameras' meshes, then the same two for 1-px points. Vertices
//! are pulled from each source's depth, colours and ids; the grid mesh is built in the vertex
//! shader with the CPU's cut rule and diagonal choice, so nothing but the images is uploaded.
//! Each fragment writes (colour, id, 1/z). The passes are read back and merged as the CPU
//! merges them (the own camera first, another taking a pixel only when nearer by
//! `OWN_CAMERA_MARGIN`; points only where no mesh landed), then the ground-plane fill and the
//! propagation run as on the CPU path. Many rings go into one submission
//! ([`GpuRewarp::rewarp_rings`]).
//!
//! Where the two paths differ: coverage of a pixel centre exactly on a triangle edge (the
//! GPU's top-left rule against the CPU's both-sides-then-z-test) and the last bits of f32
//! arithmetic; the test `gpu_matches_cpu` states the tolerance.

use crate::rewarp::{
    Neighbours, OWN_CAMERA_MARGIN, RewarpError, RewarpParams, Rewarped, RgbdView, Sources, check_views,
    depth_of, finish_target, probes, reaches,
};
use crate::rig::RigMotion;
use bytemuck::{Pod, Zeroable};
use rayon::prelude::*;
use ringaug_freespace::GroundPlane;
use ringaug_geometry::PinholeCamera;
use wgpu::util::DeviceExt;

/// Why the GPU path cannot run.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter (no Vulkan driver, or none usable).
    #[error(
        "no GPU adapter: {0} (install a Vulkan driver, e.g. Mesa's lavapipe: apt-get install \
         mesa-vulkan-drivers libvulkan1; or run the CPU path)"
    )]
    NoAdapter(String),
    /// The adapter refused a device.
    #[error("GPU device: {0}")]
    Device(String),
    /// A view the re-render cannot take.
    #[error(transparent)]
    View(#[from] RewarpError),
    /// Reading a result back failed.
    #[error("GPU read-back: {0}")]
    Readback(String),
}

/// One ring to re-render: its views, the rig motion and the frame's ground plane.
#[derive(Clone, Copy, Debug)]
pub struct RingJob<'a> {
    /// The five (or any number of) cameras' RGB-D.
    pub views: &'a [RgbdView<'a>],
    /// The static scenes of neighbouring frames ([`crate::rewarp::rewarp_ring_with`]); they are
    /// rendered into the holes on the CPU.
    pub neighbours: Neighbours<'a>,
    /// The rig motion.
    pub motion: &'a RigMotion,
    /// The frame's ground plane.
    pub ground: &'a GroundPlane,
}

/// A GPU device with the re-render's pipelines.
pub struct GpuRewarp {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    layout: wgpu::BindGroupLayout,
    mesh: wgpu::RenderPipeline,
    points: wgpu::RenderPipeline,
}

/// The shader's `Params` (16-byte rows).
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Params {
    m: [[f32; 4]; 3],
    target: [f32; 4],
    target_size: [f32; 4],
    source: [f32; 4],
    source_size: [f32; 4],
    cuts: [f32; 4],
}

/// The output format of every pass: (colour, id, 1/z bits, covered).
const OUT_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Near plane of the re-render (m), as on the CPU path.
const NEAR_M: f32 = 0.1;

impl GpuRewarp {
    /// The first Vulkan adapter (a hardware one preferred), with the pipelines built. GL is
    /// not offered: on Mesa's llvmpipe it agreed with the CPU path on depth but left 1.06% of a
    /// camera's pixels off by more than 2/255 in colour, beyond the tolerance.
    pub fn new() -> Result<Self, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
            backends: wgpu::Backends::VULKAN,
            ..wgpu::InstanceDescriptor::new_without_display_handle()
        });
        let options = wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..Default::default()
        };
        let adapter = pollster::block_on(instance.request_adapter(&options))
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("ringaug rewarp"),
            required_limits: adapter.limits(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let (layout, mesh, points) = pipelines(&device);
        Ok(Self { device, queue, info, layout, mesh, points })
    }

    /// The adapter, in words: name, backend and kind (a CPU adapter such as lavapipe gives no
    /// GPU timings).
    pub fn adapter(&self) -> String {
        format!(
            "{} ({:?}, {:?}, driver {})",
            self.info.name, self.info.backend, self.info.device_type, self.info.driver
        )
    }

    /// Every camera of `views` re-rendered from the rig moved by `motion`, as
    /// [`crate::rewarp_ring`] does.
    pub fn rewarp_ring(
        &self,
        views: &[RgbdView],
        motion: &RigMotion,
        ground: &GroundPlane,
        p: &RewarpParams,
    ) -> Result<Vec<Rewarped>, GpuError> {
        self.rewarp_ring_with(views, &Neighbours::default(), motion, ground, p)
    }

    /// [`crate::rewarp::rewarp_ring_with`] on the GPU: the sample's cameras there, the
    /// neighbouring frames into the holes on the CPU.
    pub fn rewarp_ring_with(
        &self,
        views: &[RgbdView],
        neighbours: &Neighbours,
        motion: &RigMotion,
        ground: &GroundPlane,
        p: &RewarpParams,
    ) -> Result<Vec<Rewarped>, GpuError> {
        let mut out = self.rewarp_rings(&[RingJob { views, neighbours: *neighbours, motion, ground }], p)?;
        Ok(out.pop().unwrap_or_default())
    }

    /// Many rings in one submission: every pass of every target of every ring is encoded
    /// together, read back once, then finished on the CPU in parallel.
    pub fn rewarp_rings(&self, jobs: &[RingJob], p: &RewarpParams) -> Result<Vec<Vec<Rewarped>>, GpuError> {
        for job in jobs {
            check_views(job.views)?;
            check_views(job.neighbours.views)?;
        }
        // Errors (a device out of memory for a large batch, say) come back here, not through
        // wgpu's default handler, which panics.
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let invalid = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let sources: Vec<Vec<Source>> =
            jobs.iter().map(|j| j.views.iter().map(|v| self.upload(v, p)).collect()).collect();
        let mut encoder =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rewarp") });
        let mut reads: Vec<Vec<TargetRead>> = Vec::with_capacity(jobs.len());
        for (job, srcs) in jobs.iter().zip(&sources) {
            let targets = (0..job.views.len())
                .map(|j| {
                    let target = job.motion.moved_camera(job.views[j].cam);
                    self.encode_target(&mut encoder, job.views, srcs, j, &target, p)
                })
                .collect();
            reads.push(targets);
        }
        self.queue.submit([encoder.finish()]);
        let invalid = pollster::block_on(invalid.pop());
        if let Some(e) = invalid.or(pollster::block_on(oom.pop())) {
            return Err(GpuError::Device(e.to_string()));
        }
        let buffers: Vec<&wgpu::Buffer> = reads.iter().flatten().flat_map(|t| t.passes.iter()).collect();
        map_all(&self.device, &buffers)?;
        let mut out = Vec::with_capacity(jobs.len());
        for (job, targets) in jobs.iter().zip(reads) {
            let ring: Vec<(usize, PinholeCamera, Passes)> = targets
                .into_iter()
                .enumerate()
                .map(|(j, t)| Ok((j, t.target, t.read()?)))
                .collect::<Result<_, GpuError>>()?;
            let neighbours = job.neighbours.sources(p);
            out.push(
                ring.into_par_iter()
                    .map(|(j, target, passes)| resolve(job, &neighbours, j, &target, &passes, p))
                    .collect(),
            );
        }
        Ok(out)
    }

    fn upload(&self, v: &RgbdView, p: &RewarpParams) -> Source {
        let colours: Vec<u32> = v
            .rgb
            .chunks_exact(3)
            .map(|c| u32::from(c[0]) | (u32::from(c[1]) << 8) | (u32::from(c[2]) << 16))
            .collect();
        let ids: Vec<u32> = v.ids.iter().map(|&i| u32::from(i)).collect();
        let buffer = |label: &str, contents: &[u8]| {
            self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents,
                usage: wgpu::BufferUsages::STORAGE,
            })
        };
        Source {
            depth: buffer("depth", bytemuck::cast_slice(v.depth)),
            colour: buffer("colour", bytemuck::cast_slice(&colours)),
            ids: buffer("ids", bytemuck::cast_slice(&ids)),
            probes: probes(v, p),
        }
    }

    /// The four passes of target `j` (own mesh, other meshes, own points, other points), each
    /// copied into a read-back buffer.
    fn encode_target(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        views: &[RgbdView],
        sources: &[Source],
        j: usize,
        target: &PinholeCamera,
        p: &RewarpParams,
    ) -> TargetRead {
        let (w, h) = (target.width_px, target.height_px);
        let size = wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 };
        let texture = |format, usage, label| {
            self.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let colour = texture(
            OUT_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            "rewarp out",
        );
        let depth = texture(DEPTH_FORMAT, wgpu::TextureUsages::RENDER_ATTACHMENT, "rewarp depth");
        let (colour_view, depth_view) =
            (colour.create_view(&Default::default()), depth.create_view(&Default::default()));
        // The sources that reach the target, with their bind groups.
        let groups: Vec<(usize, wgpu::BindGroup, u32)> = views
            .iter()
            .zip(sources)
            .enumerate()
            .filter_map(|(s, (view, src))| {
                let tfs = target.camera_from_vehicle().then_from(&view.cam.vehicle_from_camera);
                reaches(&src.probes, target, &tfs).then(|| {
                    let params = params(target, view.cam, &tfs, p);
                    let uniform = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("rewarp params"),
                        contents: bytemuck::bytes_of(&params),
                        usage: wgpu::BufferUsages::UNIFORM,
                    });
                    let group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("rewarp source"),
                        layout: &self.layout,
                        entries: &[
                            wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() },
                            wgpu::BindGroupEntry { binding: 1, resource: src.depth.as_entire_binding() },
                            wgpu::BindGroupEntry { binding: 2, resource: src.colour.as_entire_binding() },
                            wgpu::BindGroupEntry { binding: 3, resource: src.ids.as_entire_binding() },
                        ],
                    });
                    (s, group, view.cam.width_px * view.cam.height_px)
                })
            })
            .collect();
        let row_bytes =
            (w * 16).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let passes: [wgpu::Buffer; 4] = std::array::from_fn(|pass| {
            let (meshed, own) = (pass < 2, pass % 2 == 0);
            {
                let mut rp = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("rewarp pass"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &colour_view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &depth_view,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(0.0),
                            store: wgpu::StoreOp::Store,
                        }),
                        stencil_ops: None,
                    }),
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                });
                rp.set_pipeline(if meshed { &self.mesh } else { &self.points });
                for (s, group, pixels) in &groups {
                    if (*s == j) != own {
                        continue;
                    }
                    let sw = views[*s].cam.width_px;
                    let vertices = if meshed { 6 * (sw - 1) * (pixels / sw - 1) } else { *pixels };
                    rp.set_bind_group(0, group, &[]);
                    rp.draw(0..vertices, 0..1);
                }
            }
            let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("rewarp read-back"),
                size: u64::from(row_bytes) * u64::from(h),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            encoder.copy_texture_to_buffer(
                colour.as_image_copy(),
                wgpu::TexelCopyBufferInfo {
                    buffer: &buffer,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(row_bytes),
                        rows_per_image: Some(h),
                    },
                },
                size,
            );
            buffer
        });
        TargetRead { target: *target, row_bytes, passes }
    }
}

/// One target's four passes read back: (colour, id, 1/z bits, covered) per pixel, row-major.
type Passes = [Vec<[u32; 4]>; 4];

/// A source camera on the device.
struct Source {
    depth: wgpu::Buffer,
    colour: wgpu::Buffer,
    ids: wgpu::Buffer,
    probes: Vec<[f32; 3]>,
}

/// The read-back buffers of one target's four passes.
struct TargetRead {
    target: PinholeCamera,
    row_bytes: u32,
    passes: [wgpu::Buffer; 4],
}

impl TargetRead {
    /// The four passes as (colour, id, 1/z bits, covered) per pixel, row-major.
    fn read(&self) -> Result<Passes, GpuError> {
        let (w, h) = (self.target.width_px as usize, self.target.height_px as usize);
        let mut out: Passes = Default::default();
        for (o, b) in out.iter_mut().zip(&self.passes) {
            let view = b.get_mapped_range(..).map_err(|e| GpuError::Readback(e.to_string()))?;
            let mut px = Vec::with_capacity(w * h);
            for r in 0..h {
                let row = &view[r * self.row_bytes as usize..][..w * 16];
                px.extend(row.chunks_exact(16).map(|c| {
                    std::array::from_fn(|k| {
                        u32::from_le_bytes([c[4 * k], c[4 * k + 1], c[4 * k + 2], c[4 * k + 3]])
                    })
                }));
            }
            *o = px;
        }
        Ok(out)
    }
}

fn map_all(device: &wgpu::Device, buffers: &[&wgpu::Buffer]) -> Result<(), GpuError> {
    let (tx, rx) = std::sync::mpsc::channel();
    for b in buffers {
        let tx = tx.clone();
        b.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
    }
    drop(tx);
    device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Readback(e.to_string()))?;
    for r in rx {
        r.map_err(|e| GpuError::Readback(e.to_string()))?;
    }
    Ok(())
}

fn params(
    target: &PinholeCamera,
    source: &PinholeCamera,
    tfs: &ringaug_geometry::Rigid3<ringaug_geometry::OpenCvCamera, ringaug_geometry::OpenCvCamera>,
    p: &RewarpParams,
) -> Params {
    let (r, t) = (tfs.rotation(), tfs.translation());
    let row = |k: usize| -> [f32; 4] {
        let c = [r.x_axis, r.y_axis, r.z_axis];
        [c[0][k] as f32, c[1][k] as f32, c[2][k] as f32, t[k] as f32]
    };
    let intrinsics = |c: &PinholeCamera| {
        let i = &c.intrinsics;
        [i.f_x_px as f32, i.f_y_px as f32, i.c_x_px as f32, i.c_y_px as f32]
    };
    Params {
        m: [row(0), row(1), row(2)],
        target: intrinsics(target),
        target_size: [target.width_px as f32, target.height_px as f32, NEAR_M, p.max_triangle_px],
        source: intrinsics(source),
        source_size: [source.width_px as f32, source.height_px as f32, p.far_m, 0.0],
        cuts: [p.max_inv_depth_step, p.max_depth_ratio, 0.0, 0.0],
    }
}

/// The passes merged as the CPU path merges them, then stages 3 and 4.
fn resolve(
    job: &RingJob,
    neighbours: &Sources,
    own: usize,
    target: &PinholeCamera,
    passes: &Passes,
    p: &RewarpParams,
) -> Rewarped {
    let n = passes[0].len();
    let (mut out, mut z) = Rewarped::blank(n);
    let iz = |q: &[u32; 4]| if q[3] != 0 { f32::from_bits(q[2]) } else { 0.0 };
    // The own camera's sample unless another's is nearer by the margin.
    let pick = |own: &[u32; 4], other: &[u32; 4]| -> Option<[u32; 4]> {
        if own[3] != 0 && iz(other) <= iz(own) * (1.0 + OWN_CAMERA_MARGIN) {
            Some(*own)
        } else {
            (other[3] != 0).then_some(*other)
        }
    };
    for i in 0..n {
        let q = match pick(&passes[0][i], &passes[1][i]) {
            Some(q) => {
                out.stats.meshed += 1;
                q
            }
            None => match pick(&passes[2][i], &passes[3][i]) {
                Some(q) => {
                    out.stats.points += 1;
                    q
                }
                None => continue,
            },
        };
        let c = q[0];
        out.rgb[i * 3..i * 3 + 3].copy_from_slice(&[c as u8, (c >> 8) as u8, (c >> 16) as u8]);
        out.ids[i] = u16::try_from(q[1]).unwrap_or(u16::MAX);
        out.observed[i] = true;
        z[i] = depth_of(f32::from_bits(q[2]), p);
    }
    let rows = 0..target.height_px as usize;
    finish_target(out, z, job.views, neighbours, own, target, job.ground, p, rows)
}

fn pipelines(device: &wgpu::Device) -> (wgpu::BindGroupLayout, wgpu::RenderPipeline, wgpu::RenderPipeline) {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("rewarp.wgsl"),
        source: wgpu::ShaderSource::Wgsl(include_str!("gpu.wgsl").into()),
    });
    let storage = |binding| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    };
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("rewarp source"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            },
            storage(1),
            storage(2),
            storage(3),
        ],
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("rewarp"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let pipeline = |vs: &str, fs: &str, topology| {
        device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(vs),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some(vs),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState { topology, cull_mode: None, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Greater),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(fs),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: OUT_FORMAT,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        })
    };
    let mesh = pipeline("vs_mesh", "fs_mesh", wgpu::PrimitiveTopology::TriangleList);
    let points = pipeline("vs_point", "fs_point", wgpu::PrimitiveTopology::PointList);
    (layout, mesh, points)
}

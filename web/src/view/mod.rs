//! The road view in wgpu: WebGPU where the browser has it, WebGL2 otherwise (with
//! `Limits::downlevel_webgl2_defaults()`), drawing [`crate::scene`]'s rectangles as one
//! instanced draw. All platform glue of the page's graphics is in this file; nothing here
//! blocks on the GPU (no `device.poll(wait)`): frames are submitted and the browser
//! presents them.

use wasm_bindgen::prelude::*;
use web_sys::HtmlCanvasElement;

use crate::api::{Session, color_of, hex_color};
use crate::scene::{self, RECT_FLOATS, StripInput};

/// Background behind the strips (the page's colour), sRGB.
const CLEAR: [f64; 3] = [0.055, 0.075, 0.1];

fn js_err(what: &str, e: impl std::fmt::Display) -> JsError {
    JsError::new(&format!("{what}: {e}"))
}

/// The road view on one canvas.
#[wasm_bindgen]
pub struct RoadView {
    canvas: HtmlCanvasElement,
    surface: wgpu::Surface<'static>,
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: wgpu::SurfaceConfiguration,
    pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    instances: wgpu::Buffer,
    /// Rectangles the instance buffer holds.
    capacity: usize,
    srgb: bool,
    backend: String,
    scratch: Vec<f32>,
}

#[wasm_bindgen]
impl RoadView {
    /// Opens the GPU on `canvas`: WebGPU when `navigator.gpu` gives an adapter, WebGL2
    /// otherwise. Rejects with a message when neither works.
    pub async fn create(canvas: HtmlCanvasElement) -> Result<RoadView, JsError> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::BROWSER_WEBGPU | wgpu::Backends::GL;
        let instance = wgpu::util::new_instance_with_webgpu_detection(desc).await;
        let surface = instance
            .create_surface(wgpu::SurfaceTarget::Canvas(canvas.clone()))
            .map_err(|e| js_err("cannot draw on the canvas", e))?;
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::LowPower,
                compatible_surface: Some(&surface),
                ..Default::default()
            })
            .await
            .map_err(|e| js_err("no WebGPU or WebGL2 adapter", e))?;
        let info = adapter.get_info();
        let backend = format!("{:?} ({})", info.backend, info.name);
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("road view"),
                required_limits: wgpu::Limits::downlevel_webgl2_defaults()
                    .using_resolution(adapter.limits()),
                ..Default::default()
            })
            .await
            .map_err(|e| js_err("no GPU device", e))?;
        let caps = surface.get_capabilities(&adapter);
        // Prefer a plain (non-sRGB) format: the colours are sRGB already.
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb())
            .or(caps.formats.first().copied())
            .ok_or_else(|| JsError::new("the canvas offers no surface format"))?;
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            color_space: wgpu::SurfaceColorSpace::Auto,
            width: canvas.width().max(1),
            height: canvas.height().max(1),
            present_mode: wgpu::PresentMode::Fifo,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps
                .alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
        };
        surface.configure(&device, &config);

        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("rects"),
            source: wgpu::ShaderSource::Wgsl(include_str!("rects.wgsl").into()),
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: 16,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("rects"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let attributes = wgpu::vertex_attr_array![
            0 => Float32x2, 1 => Float32x2, 2 => Float32x4, 3 => Float32
        ];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("rects"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: (RECT_FLOATS * 4) as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &attributes,
                })],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let capacity = 1024;
        let instances = instance_buffer(&device, capacity);
        Ok(RoadView {
            canvas,
            surface,
            device,
            queue,
            config,
            pipeline,
            globals,
            bind_group,
            instances,
            capacity,
            srgb: format.is_srgb(),
            backend,
            scratch: Vec::new(),
        })
    }

    /// The graphics backend in use, e.g. "BrowserWebGpu (...)" or "Gl (...)".
    pub fn backend(&self) -> String {
        self.backend.clone()
    }

    /// Where strip `i` of `n` lies, in canvas pixels: `[top, height]` (for the page's labels).
    #[wasm_bindgen(js_name = stripLayout)]
    pub fn strip_layout(&self, i: usize, n: usize) -> Vec<f32> {
        let (top, h) = scene::strip(i, n, self.canvas.height() as f32);
        vec![top, h]
    }

    /// Draws every run of `session`, vehicles `alpha` of the way from the previous physics
    /// step to the current one. Follows the canvas's size.
    pub fn render(&mut self, session: &Session, alpha: f32) -> Result<(), JsError> {
        let (w, h) = (self.canvas.width().max(1), self.canvas.height().max(1));
        if (w, h) != (self.config.width, self.config.height) {
            self.config.width = w;
            self.config.height = h;
            self.surface.configure(&self.device, &self.config);
        }
        let runs = session.comparison().runs();
        let inputs: Vec<StripInput<'_>> = runs
            .iter()
            .map(|r| StripInput {
                world: r.world(),
                prev: r.prev(),
                highlight: hex_color(color_of(r.policy_name())),
            })
            .collect();
        let rects = scene::build(&inputs, w as f32, h as f32, alpha);
        if rects.len() > self.capacity {
            self.capacity = rects.len().next_power_of_two();
            self.instances = instance_buffer(&self.device, self.capacity);
        }
        self.scratch.clear();
        self.scratch.extend(rects.iter().flat_map(|r| r.floats()));
        self.queue
            .write_buffer(&self.instances, 0, &f32_bytes(&self.scratch));
        let g = [w as f32, h as f32, if self.srgb { 1.0 } else { 0.0 }, 0.0];
        self.queue.write_buffer(&self.globals, 0, &f32_bytes(&g));

        let frame = match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                // Skip this frame; the next one draws on a fresh configuration.
                self.surface.configure(&self.device, &self.config);
                return Ok(());
            }
            _ => return Ok(()),
        };
        let view = frame
            .texture
            .create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("road"),
            });
        {
            let clear = if self.srgb {
                CLEAR.map(srgb_to_linear)
            } else {
                CLEAR
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("road"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: clear[0],
                            g: clear[1],
                            b: clear[2],
                            a: 1.0,
                        }),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.set_vertex_buffer(0, self.instances.slice(..));
            pass.draw(0..6, 0..rects.len() as u32);
        }
        self.queue.submit([encoder.finish()]);
        self.queue.present(frame);
        Ok(())
    }
}

fn instance_buffer(device: &wgpu::Device, rects: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("rects"),
        size: (rects * RECT_FLOATS * 4) as u64,
        usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

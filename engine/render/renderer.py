"""Headless rendering with moderngl over EGL (no window, no display server needed).

`Renderer` is the object the render system drives (`engine.renderer`): `update_block(entity,
mesh, alive)` uploads (or drops) one block's GPU buffers — only when the system says the block
changed — and `draw(engine)` draws a frame into an offscreen framebuffer: Lambert + ambient
shading by material colour (walls coloured by each block's appearance, see engine/palette.py), a
ground plane with a 5 cm grid, and a camera that frames every block from a 3/4 view (or from
straight above with `view="top"`). `read_image()` returns the frame as a Pillow image.

`render_pngs(engine, out_dir)` renders `render.png` (3/4 view) and `render_top.png` (plan view),
1280x800, opaque, and returns the file names written.

Ambient occlusion (on by default; `Renderer(ao=False)` / `renderer.ao = False` draws exactly the
picture without it): screen-space, at half resolution, from a pre-pass of view distances and
normals; 16 fixed kernel points (seeded, the same every frame), a 4x4 blur, upsampled by depth
and normal. It darkens wall-ground corners, the ground beside blocks, window reveals and the wall
under ledges. Idle frames copy the kept scene layer and do no AO work; a frame that redraws the
scene pays ~25-35 ms for it at 1280x720 on llvmpipe (negligible on a GPU). docs/rendering.md
has the passes, the choices and the measurements.

The GL context is created once per process (`moderngl.create_standalone_context(backend="egl")`).
Where that fails (no libEGL, no Mesa/GPU driver) every entry point raises a RuntimeError saying
what is missing; nothing crashes at import time.
"""
from __future__ import annotations

import io
import os
import threading
import time

import numpy as np

from buildingsketch.engine.input.projection import look_at, orthographic, perspective

from buildingsketch.engine.mesh import Mesh
from buildingsketch.engine.palette import BACKGROUND_RGB, GRID_RGB, GROUND_RGB, palette, wall_kind  # noqa: F401
from buildingsketch.engine.render.preview import PREVIEW_ALPHA, PREVIEW_FADE

DEFAULT_SIZE = (1280, 800)
GRID_STEP = 0.05  # workspace metres (5 m at 1:100)

_ctx = None
_ctx_error: str | None = None
_ctx_lock = threading.Lock()


def get_context():
    """The process-wide standalone EGL context (created on first use)."""
    global _ctx, _ctx_error
    with _ctx_lock:
        if _ctx is not None:
            return _ctx
        if _ctx_error is not None:
            raise RuntimeError(_ctx_error)
        try:
            import moderngl
        except ImportError as e:
            _ctx_error = f"headless rendering needs the 'moderngl' package ({e})"
            raise RuntimeError(_ctx_error) from None
        try:
            _ctx = moderngl.create_standalone_context(backend="egl")
        except Exception as e:
            _ctx_error = ("headless rendering needs an EGL-capable OpenGL 3.3 driver (libEGL plus Mesa "
                          "llvmpipe or a GPU driver, e.g. apt-get install libegl1 libgl1-mesa-dri): "
                          f"moderngl.create_standalone_context(backend='egl') failed: {type(e).__name__}: {e}")
            raise RuntimeError(_ctx_error) from None
        return _ctx


def egl_available() -> tuple[bool, str]:
    """(True, renderer name) or (False, why not)."""
    try:
        ctx = get_context()
    except RuntimeError as e:
        return False, str(e)
    return True, str(ctx.info.get("GL_RENDERER", "?"))


def is_software(ctx) -> bool:
    """Whether `ctx` renders on the CPU (Mesa llvmpipe / softpipe, SwiftShader): there every pass
    over the blocks' vertices is CPU time."""
    name = str(ctx.info.get("GL_RENDERER", "")).lower()
    return any(k in name for k in ("llvmpipe", "softpipe", "swrast", "swiftshader"))


_BLOCK_VS = """
#version 330
uniform mat4 mvp;
uniform mat4 light_mvp;
uniform mat4 view;
in vec3 in_pos;
in vec3 in_normal;
in vec3 in_color;
out vec3 v_normal;
out vec3 v_color;
out vec4 v_light;
out float v_depth;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_depth = (view * vec4(in_pos, 1.0)).z;
    v_normal = in_normal;
    v_color = in_color;
    // normal offset: look the shadow map up a little off the surface, so recessed glass and
    // other faces at a grazing angle to the sun do not shadow themselves (acne)
    v_light = light_mvp * vec4(in_pos + in_normal * 0.0006, 1.0);
}
"""

# The scene shaders' ambient occlusion lookup (the map is made by _ambient_occlusion, see _SSAO_FS)
_AO_FN = """
// the blurred half-resolution AO map, upsampled: of the 4 nearest texels, those of this
// fragment's surface count: its depth (a texel of a nearer or farther surface would draw a halo)
// and, where any such texel has it, its normal (a wall pixel must not take the AO of the sliver of
// ledge beside it); none of them: no AO
uniform sampler2D ao_map;     // (ao, packed view distance; 0 for the sky)
uniform sampler2D ao_normal;  // the pre-pass's view-space normals
uniform mat4 view;
uniform float use_ao;
uniform vec2 ao_scale;  // AO map texels per framebuffer pixel
uniform float ao_tol;   // depth difference that counts as another surface
uniform float depth_far;
AO_PACK
float ao(vec3 n) {
    if (use_ao < 0.5) return 1.0;
    vec3 nv = mat3(view) * n;
    vec2 t = gl_FragCoord.xy * ao_scale - 0.5;
    ivec2 b = ivec2(floor(t));
    vec2 f = t - floor(t);
    ivec2 hi = textureSize(ao_map, 0) - 1;
    float sum = 0.0, wsum = 0.0, nsum = 0.0, nwsum = 0.0;
    for (int j = 0; j < 2; j++) {
        for (int i = 0; i < 2; i++) {
            ivec2 q = clamp(b + ivec2(i, j), ivec2(0), hi);
            vec4 a = texelFetch(ao_map, q, 0);
            float w = (i == 0 ? 1.0 - f.x : f.x) * (j == 0 ? 1.0 - f.y : f.y) + 1e-3;
            float dz = abs(unpack_depth(a.yzw) * depth_far + v_depth);
            w *= is_geometry(a.yzw) ? max(1.0 - dz / ao_tol, 0.0) : 0.0;
            sum += w * a.x;
            wsum += w;
            float nw = dot(texelFetch(ao_normal, q, 0).xyz * 2.0 - 1.0, nv) > 0.9 ? w : 0.0;
            nsum += nw * a.x;
            nwsum += nw;
        }
    }
    if (nwsum > 1e-5) return nsum / nwsum;
    return wsum > 1e-5 ? sum / wsum : 1.0;
}
"""

# Lambert + ambient, with one filtered shadow-map lookup (the sun's depth map) where shadows are on,
# and ambient occlusion darkening the ambient light fully and the sunlight by AO_DIRECT
_BLOCK_FS = """
#version 330
uniform vec3 light_dir;
uniform float ambient;
uniform sampler2DShadow shadow_map;
uniform sampler2DShadow shadow_moving;  // during a drag: the moving blocks' map (see draw)
uniform float shadows;
uniform float split;
uniform float alpha;  // 1 for blocks; the live preview is translucent
uniform float fade;   // 0 for blocks; the preview's colours are mixed towards white
in vec3 v_normal;
in vec3 v_color;
in vec4 v_light;
in float v_depth;
out vec4 f_color;
AO_FN
float lit() {
    vec3 p = v_light.xyz / v_light.w * 0.5 + 0.5;
    if (shadows < 0.5 || p.x < 0.0 || p.x > 1.0 || p.y < 0.0 || p.y > 1.0 || p.z > 1.0) return 1.0;
    float v = texture(shadow_map, vec3(p.xy, p.z - 0.0015));  // hardware compare, bilinear PCF
    return split > 0.5 ? min(v, texture(shadow_moving, vec3(p.xy, p.z - 0.0015))) : v;
}
void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    float d = max(dot(n, light_dir), 0.0);
    float a = ao(n);
    vec3 c = v_color * (ambient * a + (1.0 - ambient) * d * lit() * mix(1.0, a, AO_DIRECT));
    f_color = vec4(mix(c, vec3(1.0), fade), alpha);
}
"""

_DEPTH_VS = """
#version 330
uniform mat4 light_mvp;
in vec3 in_pos;
void main() { gl_Position = light_mvp * vec4(in_pos, 1.0); }
"""

_DEPTH_FS = """
#version 330
void main() { }
"""

# -- ambient occlusion (screen space, half resolution) -------------------------------------------
# Every AO texture is 8 bits a channel: on llvmpipe a texel fetch from a float texture costs about
# three times one from RGBA8, and the fetches are these passes' cost. A view distance is packed
# into three channels (24 bits of distance / depth_far: micrometres at the 100 m far plane).
_AO_PACK = """
vec3 pack_depth(float v) {
    uint d = uint(clamp(v, 0.0, 1.0) * 16777215.0 + 0.5);
    return vec3(float(d >> 16u), float((d >> 8u) & 255u), float(d & 255u)) / 255.0;
}
float unpack_depth(vec3 c) {
    uvec3 b = uvec3(c * 255.0 + 0.5);
    return float((b.x << 16u) | (b.y << 8u) | b.z) / 16777215.0;
}
bool is_geometry(vec3 c) { return c != vec3(0.0); }  // the sky is cleared to 0
"""

# Pre-pass: the blocks and the ground into a half-resolution buffer of view distances (alpha 1
# where there is geometry, 0 for the sky) and view-space normals.
_GBUF_VS = """
#version 330
uniform mat4 mvp;
uniform mat4 view;
in vec3 in_pos;
in vec3 in_normal;
out vec3 v_pos;
out vec3 v_normal;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_pos = (view * vec4(in_pos, 1.0)).xyz;
    v_normal = mat3(view) * in_normal;
}
"""

_GBUF_FS = """
#version 330
uniform float depth_far;
in vec3 v_pos;
in vec3 v_normal;
layout(location = 0) out vec4 f_depth;
layout(location = 1) out vec4 f_normal;
AO_PACK
void main() {
    f_depth = vec4(pack_depth(-v_pos.z / depth_far), 1.0);
    f_normal = vec4(normalize(v_normal) * 0.5 + 0.5, 1.0);
}
"""

_FULLSCREEN_VS = """
#version 330
in vec2 in_pos;
void main() { gl_Position = vec4(in_pos, 0.0, 1.0); }
"""

# What the classify and SSAO passes share: the pre-pass's textures and a texel's view-space position
_SSAO_COMMON = """
#version 330
uniform sampler2D depth_tex;
uniform sampler2D normal_tex;
uniform mat4 proj;
uniform float radius;
uniform float bias;
uniform float ortho;  // 1: an orthographic projection (view rays parallel to -z)
uniform float depth_far;
uniform vec2 ray_a;  // texel -> view-space x, y: (ray_a * k + ray_b), times the distance unless ortho
uniform vec2 ray_b;
out vec4 f_ao;  // (ao, p's packed view distance; 0 for the sky): what the blur reads
AO_PACK
// the view-space position of what texel k shows, from its packed distance c
vec3 view_pos(ivec2 k, vec3 c) {
    float d = unpack_depth(c) * depth_far;
    return vec3((ray_a * vec2(k) + ray_b) * mix(d, 1.0, ortho), -d);
}
"""

# Which texels need the kernel at all (llvmpipe runs a shader's every instruction whatever its
# early returns, but skips the texels a depth test rejects before shading): those not sky whose
# surroundings (4 texels at the radius, on the screen) do not all lie on their own plane.
# Writes AO 1 everywhere, depth 1 where the kernel must run, 0 where not (open ground, the middle
# of a flat wall: most of a frame); the SSAO pass then draws at depth 0.5 with the test "<".
# Something thin between the 4 texels can be missed: it goes without AO.
_AO_CLASSIFY_FS = _SSAO_COMMON + """
const vec2 RING[4] = vec2[4](vec2(1.0, 0.0), vec2(0.0, 1.0), vec2(-1.0, 0.0), vec2(0.0, -1.0));
void main() {
    ivec2 c = ivec2(gl_FragCoord.xy);
    vec4 D = texelFetch(depth_tex, c, 0);
    f_ao = vec4(1.0, D.a > 0.5 ? D.rgb : vec3(0.0));
    gl_FragDepth = 0.0;
    if (D.a < 0.5) return;
    ivec2 hi = textureSize(depth_tex, 0) - 1;
    vec3 p = view_pos(c, D.rgb);
    vec3 n = normalize(texelFetch(normal_tex, c, 0).xyz * 2.0 - 1.0);
    float px = radius * proj[1][1] * 0.5 * float(hi.y + 1) / mix(max(-p.z, 1e-6), 1.0, ortho);
    for (int i = 0; i < 4; i++) {
        ivec2 k = clamp(c + ivec2(RING[i] * px + 0.5), ivec2(0), hi);
        vec4 Q = texelFetch(depth_tex, k, 0);
        if (Q.a > 0.5 && abs(dot(n, view_pos(k, Q.rgb) - p)) > bias) gl_FragDepth = 1.0;
    }
}
"""

# Hemisphere SSAO (Crytek / Chapman style): a fixed kernel of points in the hemisphere about the
# normal, turned per pixel by a tiled 4x4 noise texture (both from a seeded RNG, so every frame
# and every run is the same); a point is occluded where the surface seen at its screen position
# is in front of it, fully once by a quarter of the radius (a hard step draws streaks where a
# few points fall on a wall and their neighbours' do not). A surface on p's own plane never occludes (at half resolution a texel of
# ground seen at a grazing angle spans more depth than the radius: compared by its centre's depth,
# flat ground would darken itself in bands). Occluders more than the radius in front of
# the point fade out by twice it (the ground seen behind a tower's silhouette is not darkened by
# the tower: no halo). Sky and off-screen samples never occlude.
_SSAO_FS = _SSAO_COMMON + """
uniform sampler2D noise_tex;
uniform vec3 kernel[AO_SAMPLES];
uniform float power;  // contrast: > 1 darkens the occluded parts more
void main() {
    ivec2 c = ivec2(gl_FragCoord.xy);
    vec2 size = vec2(textureSize(depth_tex, 0));
    vec4 D = texelFetch(depth_tex, c, 0);
    vec3 p = view_pos(c, D.rgb);
    vec3 n = normalize(texelFetch(normal_tex, c, 0).xyz * 2.0 - 1.0);
    vec3 r = texelFetch(noise_tex, c & 3, 0).xyz * 2.0 - 1.0;
    vec3 t = r - n * dot(r, n);
    if (dot(t, t) < 1e-6) t = abs(n.x) < 0.9 ? vec3(1.0, 0.0, 0.0) - n * n.x : vec3(0.0, 1.0, 0.0) - n * n.y;
    t = normalize(t);
    mat3 tbn = mat3(t, cross(n, t), n);
    float occ = 0.0;
    for (int i = 0; i < AO_SAMPLES; i++) {
        vec3 s = p + tbn * kernel[i] * radius;
        vec4 o = proj * vec4(s, 1.0);
        vec2 uv = o.xy / o.w * 0.5 + 0.5;
        ivec2 k = ivec2(uv * size);
        vec4 Q = texelFetch(depth_tex, clamp(k, ivec2(0), ivec2(size) - 1), 0);
        vec3 q = view_pos(k, Q.rgb);
        bool counts = o.w > 0.0 && all(greaterThanEqual(uv, vec2(0.0))) && all(lessThan(uv, vec2(1.0)))
                      && Q.a > 0.5 && abs(dot(n, q - p)) >= bias;  // on screen, not sky, not p's plane
        float range = 1.0 - smoothstep(radius, 2.0 * radius, abs(p.z - q.z));
        occ += (counts ? smoothstep(bias, 0.25 * radius, q.z - s.z) : 0.0) * range;
    }
    f_ao = vec4(pow(1.0 - occ / float(AO_SAMPLES), power), D.rgb);
}
"""

# A 4x4 box blur (exactly one noise tile, so the noise pattern averages out; in two passes, 4 texels
# across then 4 down) over the texels of the same surface (depth within ao_tol, normal within ~25
# degrees): AO never bleeds across a silhouette, nor from a ledge's top into the wall above it.
# In and out the SSAO pass's layout.
_AO_BLUR_FS = """
#version 330
uniform sampler2D ao_tex;
uniform sampler2D normal_tex;
uniform float ao_tol;
uniform float depth_far;
uniform ivec2 dir;  // (1, 0) across, (0, 1) down
out vec4 f_ao;
AO_PACK
void main() {
    ivec2 c = ivec2(gl_FragCoord.xy);
    vec4 A = texelFetch(ao_tex, c, 0);
    if (!is_geometry(A.yzw)) { f_ao = A; return; }
    float z = unpack_depth(A.yzw) * depth_far;
    vec3 n = texelFetch(normal_tex, c, 0).xyz * 2.0 - 1.0;
    ivec2 hi = textureSize(ao_tex, 0) - 1;
    float sum = 0.0, wsum = 0.0;
    for (int i = -2; i < 2; i++) {
        ivec2 q = clamp(c + dir * i, ivec2(0), hi);
        vec4 Q = texelFetch(ao_tex, q, 0);
        bool same = is_geometry(Q.yzw) && abs(unpack_depth(Q.yzw) * depth_far - z) < ao_tol
                    && dot(texelFetch(normal_tex, q, 0).xyz * 2.0 - 1.0, n) > 0.9;
        float w = same ? 1.0 : 0.0;
        sum += w * Q.x;
        wsum += w;
    }
    f_ao = vec4(sum / max(wsum, 1.0), A.yzw);
}
"""

AO_SAMPLES = 16
AO_RADIUS = 0.04  # workspace metres (4 m at 1:100, a bit over a floor): wall-ground corners, eaves, window reveals
AO_POWER = 2.0
AO_DIRECT = 0.5    # how much of the AO also dims direct sunlight (1 = all of it, 0 = ambient only)
AO_SEED = 11


def ao_kernel(n: int = AO_SAMPLES, seed: int = AO_SEED) -> np.ndarray:
    """(n, 3) float32 points in the unit hemisphere about +z, denser near the centre (close
    occluders weigh more); none flatter than ~20 degrees above the tangent plane, so a
    slightly curved, tessellated surface does not occlude itself."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.4 * np.linalg.norm(v[:, :2], axis=1)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    scale = 0.2 + 0.8 * (np.arange(n) / n) ** 2
    v *= (scale * rng.uniform(0.5, 1.0, size=n))[:, None]
    return v.astype(np.float32)


def ao_noise(seed: int = AO_SEED) -> np.ndarray:
    """(4, 4, 3) float32 unit vectors in the xy plane: each pixel's turn of the kernel about its
    normal, tiled over the screen."""
    rng = np.random.default_rng(seed + 1)
    a = rng.uniform(0.0, 2.0 * np.pi, size=(4, 4))
    return np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=-1).astype(np.float32)


class _AmbientOcclusion:
    """The AO passes' GL objects (see Renderer._ambient_occlusion): the half-resolution pre-pass
    of view distances and normals, the classify and SSAO passes, the blur, and the blurred map
    (`result`) the scene shaders sample."""

    def __init__(self, ctx, size: tuple[int, int]):
        self.ctx = ctx
        self.size = (max(1, (size[0] + 1) // 2), max(1, (size[1] + 1) // 2))
        pack = lambda src: src.replace("AO_PACK", _AO_PACK)
        self.gbuf_prog = ctx.program(vertex_shader=_GBUF_VS, fragment_shader=pack(_GBUF_FS))
        self.ssao_prog = ctx.program(vertex_shader=_FULLSCREEN_VS,
                                     fragment_shader=pack(_SSAO_FS).replace("AO_SAMPLES", str(AO_SAMPLES)))
        self.classify_prog = ctx.program(vertex_shader=_FULLSCREEN_VS, fragment_shader=pack(_AO_CLASSIFY_FS))
        self.blur_prog = ctx.program(vertex_shader=_FULLSCREEN_VS, fragment_shader=pack(_AO_BLUR_FS))
        self.dist = ctx.texture(self.size, 4)  # packed view distance, alpha 1 on geometry
        self.normal = ctx.texture(self.size, 4)
        self.raw = ctx.texture(self.size, 4)  # (ao, packed distance), the SSAO pass's
        self.across = ctx.texture(self.size, 4)  # blurred across, not yet down
        self.result = ctx.texture(self.size, 4)
        for t in (self.dist, self.normal, self.raw, self.across, self.result):
            t.filter = (ctx.NEAREST, ctx.NEAREST)  # texelFetch only
            t.repeat_x = t.repeat_y = False
        self.noise = ctx.texture((4, 4), 3, np.round((ao_noise() * 0.5 + 0.5) * 255).astype(np.uint8).tobytes())
        self.noise.filter = (ctx.NEAREST, ctx.NEAREST)
        self.depth = ctx.depth_renderbuffer(self.size)
        self.gbuf_fbo = ctx.framebuffer(color_attachments=[self.dist, self.normal], depth_attachment=self.depth)
        self.needs_kernel = ctx.depth_renderbuffer(self.size)  # the classify pass's mask
        self.raw_fbo = ctx.framebuffer(color_attachments=[self.raw], depth_attachment=self.needs_kernel)
        self.across_fbo = ctx.framebuffer(color_attachments=[self.across])
        self.result_fbo = ctx.framebuffer(color_attachments=[self.result])
        self.ssao_prog["kernel"].write(ao_kernel().tobytes())
        self.tri = ctx.buffer(np.array([-1.0, -1.0, 3.0, -1.0, -1.0, 3.0], dtype=np.float32).tobytes())
        self.ssao_vao = ctx.vertex_array(self.ssao_prog, [(self.tri, "2f", "in_pos")])
        self.classify_vao = ctx.vertex_array(self.classify_prog, [(self.tri, "2f", "in_pos")])
        self.blur_vao = ctx.vertex_array(self.blur_prog, [(self.tri, "2f", "in_pos")])

    def release(self) -> None:
        for obj in (self.ssao_vao, self.classify_vao, self.blur_vao, self.tri, self.gbuf_fbo, self.raw_fbo,
                    self.needs_kernel, self.classify_prog, self.across_fbo,
                    self.result_fbo, self.depth, self.noise, self.dist, self.normal, self.raw, self.across, self.result,
                    self.gbuf_prog, self.ssao_prog, self.blur_prog):
            obj.release()


_GROUND_VS = """
#version 330
uniform mat4 mvp;
uniform mat4 light_mvp;
uniform mat4 view;
in vec3 in_pos;
out vec3 v_pos;
out vec4 v_light;
out float v_depth;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_depth = (view * vec4(in_pos, 1.0)).z;
    v_pos = in_pos;
    v_light = light_mvp * vec4(in_pos, 1.0);
}
"""

# The grid fades where a cell gets smaller than a few pixels (fwidth of the cell coordinate) and
# with distance from the eye, so far-away lines never alias into moire; every 10th line is darker.
_GROUND_FS = """
#version 330
uniform float step;
uniform vec3 ground;
uniform vec3 grid;
uniform vec3 eye;
uniform float fade_dist;
uniform sampler2DShadow shadow_map;
uniform sampler2DShadow shadow_moving;
uniform float shadows;
uniform float split;
in vec3 v_pos;
in vec4 v_light;
in float v_depth;
out vec4 f_color;
AO_FN
float lines(vec2 xz, float s) {
    vec2 g = xz / s;
    vec2 w = fwidth(g);
    vec2 l = abs(fract(g - 0.5) - 0.5) / max(w, vec2(1e-6));
    float line = 1.0 - min(min(l.x, l.y), 1.0);
    return line * (1.0 - smoothstep(0.12, 0.45, max(w.x, w.y)));
}
float lit() {
    vec3 p = v_light.xyz / v_light.w * 0.5 + 0.5;
    if (shadows < 0.5 || p.x < 0.0 || p.x > 1.0 || p.y < 0.0 || p.y > 1.0 || p.z > 1.0) return 1.0;
    float v = texture(shadow_map, vec3(p.xy, p.z - 0.002));  // hardware compare, bilinear PCF
    return split > 0.5 ? min(v, texture(shadow_moving, vec3(p.xy, p.z - 0.002))) : v;
}
void main() {
    vec2 xz = v_pos.xz;
    float fade = 1.0 - smoothstep(fade_dist * 0.4, fade_dist, distance(v_pos, eye));
    float line = max(lines(xz, step) * 0.6, lines(xz, step * 10.0)) * fade;
    vec2 a = abs(xz) / max(fwidth(xz), vec2(1e-6));
    float axis = (1.0 - min(min(a.x, a.y) / 1.5, 1.0)) * fade;
    vec3 c = mix(ground, grid, max(line, axis));
    float occ = ao(vec3(0.0, 1.0, 0.0));
    f_color = vec4(c * (0.72 * occ + 0.28 * lit() * mix(1.0, occ, AO_DIRECT)), 1.0);
}
"""

_GUIDE_VS = """
#version 330
uniform mat4 mvp;
in vec3 in_pos;
in vec4 in_color;
out vec4 v_color;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_color = in_color;
}
"""

_GUIDE_FS = """
#version 330
in vec4 v_color;
out vec4 f_color;
void main() { f_color = v_color; }
"""

# present(): the frame into a window, samples averaged in a shader (see Renderer.present)
_PRESENT_VS = _FULLSCREEN_VS

_PRESENT_MS_FS = """
#version 330
uniform sampler2DMS tex;
out vec4 f_color;
void main() {
    ivec2 c = ivec2(gl_FragCoord.xy);
    vec4 sum = vec4(0.0);
    for (int i = 0; i < SAMPLES; i++) sum += texelFetch(tex, c, i);
    f_color = vec4((sum / float(SAMPLES)).rgb, 1.0);
}
"""

_PRESENT_FS = """
#version 330
uniform sampler2D tex;
out vec4 f_color;
void main() { f_color = vec4(texelFetch(tex, ivec2(gl_FragCoord.xy), 0).rgb, 1.0); }
"""

def _far_plane(proj: np.ndarray) -> float:
    """The far plane's distance of a GL perspective or orthographic projection (the AO passes
    pack view distances as a fraction of it)."""
    if abs(proj[3, 3] - 1.0) < 1e-9:  # orthographic
        far = (proj[2, 3] - 1.0) / proj[2, 2]
    else:
        far = proj[2, 3] / (proj[2, 2] + 1.0) if abs(proj[2, 2] + 1.0) > 1e-12 else np.inf
    return float(far) if np.isfinite(far) and 0.0 < far < 1e4 else 1e4


def _with_ao(fs: str) -> str:
    return fs.replace("AO_FN", _AO_FN).replace("AO_PACK", _AO_PACK).replace("AO_DIRECT", repr(float(AO_DIRECT)))


BLOCK_FLOATS = 9  # position, flat face normal, colour
SHADOW_SIZE = 2048


def block_vertex_data(mesh: Mesh, wall: str = "brick", pose=None) -> np.ndarray:
    """Interleaved float32 (3F, 9): position, normal, material colour (walls by `wall`). Normals
    are the exporters' (export.prepare_parts): smooth over curved surfaces (a cylinder, a dome),
    flat on planar faces. Colours are baked in so that every block, whatever its appearance,
    draws in one call. `pose` = (translation, yaw, pivot) places an unplaced mesh: the smoothing
    is memoized by the mesh's content, so a block being dragged re-uses it and only the
    placement is redone each frame."""
    from buildingsketch.engine.io.export import prepare_parts

    parts = prepare_parts(mesh)
    if not parts:
        return np.zeros((0, BLOCK_FLOATS), dtype=np.float32)
    pal = np.asarray(palette(wall), dtype=np.float32)[:, :3]
    pos = np.concatenate([p.positions[p.indices.reshape(-1)] for p in parts]).astype(np.float64)
    nrm = np.concatenate([p.normals[p.indices.reshape(-1)] for p in parts]).astype(np.float64)
    col = np.concatenate([np.repeat(pal[p.material][None, :], 3 * len(p.indices), axis=0) for p in parts])
    if pose is not None:
        from buildingsketch.engine.geometry.templates import yaw_matrix

        translation, yaw, pivot = pose
        rot = yaw_matrix(yaw).T  # the turn Mesh.transformed makes, for row vectors
        pv = np.asarray(pivot, dtype=np.float64)
        pos = (pos - pv) @ rot + pv + np.asarray(translation, dtype=np.float64)
        nrm = nrm @ rot
    return np.ascontiguousarray(np.concatenate([pos.astype(np.float32), nrm.astype(np.float32), col], axis=1),
                                dtype=np.float32)


class _BlockPool:
    """Every block's vertices in one GPU buffer: a block owns a range (first fit from freed
    ranges, else appended; the buffer doubles when full). A block's change rewrites only its
    range; a dropped block's range is zeroed (degenerate triangles draw nothing). So the whole
    scene is one draw call, and an idle frame uploads nothing."""

    def __init__(self, ctx, progs, capacity: int = 1 << 14):  # progs: (colour, sun depth, AO pre-pass)
        self.ctx, self.progs = ctx, progs
        self.capacity = capacity
        self.buf = ctx.buffer(reserve=capacity * BLOCK_FLOATS * 4)
        self.vaos = self._vaos()
        self.ranges: dict[int, tuple[int, int]] = {}  # entity -> (first vertex, count)
        self.free: list[tuple[int, int]] = []
        self.end = 0  # vertices in use, holes included

    def _vaos(self):
        block, depth, gbuf = self.progs
        return (self.ctx.vertex_array(block, [(self.buf, "3f 3f 3f", "in_pos", "in_normal", "in_color")]),
                self.ctx.vertex_array(depth, [(self.buf, "3f 24x", "in_pos")]),
                self.ctx.vertex_array(gbuf, [(self.buf, "3f 3f 12x", "in_pos", "in_normal")]))

    def put(self, entity: int, data: np.ndarray) -> None:
        self.drop(entity)
        n = len(data)
        start = None
        for i, (s, c) in enumerate(self.free):
            if c >= n:
                start = s
                self.free[i] = (s + n, c - n)
                if c == n:
                    del self.free[i]
                break
        if start is None:
            start = self.end
            if start + n > self.capacity:
                self._grow(start + n)
            self.end = start + n
        self.buf.write(data.tobytes(), offset=start * BLOCK_FLOATS * 4)
        self.ranges[entity] = (start, n)

    def drop(self, entity: int) -> None:
        r = self.ranges.pop(entity, None)
        if r is None:
            return
        s, c = r
        if c:
            self.buf.write(bytes(c * BLOCK_FLOATS * 4), offset=s * BLOCK_FLOATS * 4)
        merged: list[tuple[int, int]] = []  # coalesce neighbouring holes
        for fs, fc in sorted(self.free + [r]):
            if merged and merged[-1][0] + merged[-1][1] == fs:
                merged[-1] = (merged[-1][0], merged[-1][1] + fc)
            else:
                merged.append((fs, fc))
        if merged and merged[-1][0] + merged[-1][1] == self.end:  # a hole at the end: shrink
            self.end = merged.pop()[0]
        self.free = merged

    def _grow(self, need: int) -> None:
        cap = self.capacity
        while cap < need:
            cap *= 2
        new = self.ctx.buffer(reserve=cap * BLOCK_FLOATS * 4)
        if self.end:
            self.ctx.copy_buffer(new, self.buf, size=self.end * BLOCK_FLOATS * 4)
        for v in self.vaos:
            v.release()
        self.buf.release()
        self.buf, self.capacity = new, cap
        self.vaos = self._vaos()

    def release(self) -> None:
        for v in self.vaos:
            v.release()
        self.buf.release()


class Renderer:
    """Offscreen renderer of an engine's blocks (see the module docstring)."""

    def __init__(self, size: tuple[int, int] = DEFAULT_SIZE, samples: int = 4, ctx=None, shadows: bool = True,
                 ao: bool = True):
        from buildingsketch.engine.render.guides import StrokeInk

        self.ctx = ctx if ctx is not None else get_context()
        self.size = (int(size[0]), int(size[1]))
        ctx = self.ctx
        self._block_prog = ctx.program(vertex_shader=_BLOCK_VS, fragment_shader=_with_ao(_BLOCK_FS))
        self._depth_prog = ctx.program(vertex_shader=_DEPTH_VS, fragment_shader=_DEPTH_FS)
        self._ground_prog = ctx.program(vertex_shader=_GROUND_VS, fragment_shader=_with_ao(_GROUND_FS))
        self._guide_prog = ctx.program(vertex_shader=_GUIDE_VS, fragment_shader=_GUIDE_FS)
        # ambient occlusion (see _SSAO_FS); `ao` off draws exactly the picture without it
        self.ao = bool(ao)
        # False: frames whose view or blocks changed since the last frame are drawn without AO,
        # and AO comes in on the first frame that sees them unchanged (when the scene layer is
        # kept). On a software renderer (llvmpipe) AO's second pass over every block costs a
        # redrawn frame 20-60 ms; an app that orbits or drags there sets this (is_software()).
        self.ao_while_moving = True
        self.ao_radius = AO_RADIUS
        self._ao = _AmbientOcclusion(ctx, self.size)
        self._ground_vbo = ctx.buffer(reserve=6 * 6 * 4, dynamic=True)  # position, normal (up)
        self._ground_vao = ctx.vertex_array(self._ground_prog, [(self._ground_vbo, "3f 12x", "in_pos")])
        self._ground_gbuf_vao = ctx.vertex_array(self._ao.gbuf_prog,
                                                 [(self._ground_vbo, "3f 3f", "in_pos", "in_normal")])
        self._guide_vbo = ctx.buffer(reserve=1 << 16, dynamic=True)
        self._guide_vao = ctx.vertex_array(self._guide_prog, [(self._guide_vbo, "3f 4f", "in_pos", "in_color")])
        self._pool = _BlockPool(ctx, (self._block_prog, self._depth_prog, self._ao.gbuf_prog))
        self.shadows = bool(shadows)
        self._shadow_tex = ctx.depth_texture((SHADOW_SIZE, SHADOW_SIZE))
        self._shadow_tex.compare_func = "<="  # the shaders' sampler2DShadow compares; LINEAR: 2x2 PCF
        self._shadow_tex.filter = (ctx.LINEAR, ctx.LINEAR)
        self._shadow_tex.repeat_x = self._shadow_tex.repeat_y = False
        self._shadow_fbo = ctx.framebuffer(depth_attachment=self._shadow_tex)
        self._shadow_key = None  # (pool version, light box): the map is redrawn only when it changes
        # While the same few blocks change frame after frame (a drag), the sun's map holds all
        # the others and is kept; each frame redraws only a second map of the moving blocks,
        # and the shaders take the darker of the two. On llvmpipe redrawing 1,000 blocks' depth
        # was most of a drag frame.
        self.shadow_split = True
        self.shadow_split_used = False  # whether the last frame's shadows came from the two maps
        self._touched: set[int] = set()  # blocks updated since the last frame
        self._moving: frozenset = frozenset()  # those of the last frame
        self._static_version = 0  # bumped when a block outside `_moving` changes
        self._static_key = None  # what the sun's map holds while split (None: every block)
        self._moving_tex = self._moving_fbo = None  # made on first use
        self._version = 0  # bumped on every block change
        self._light_cache = None  # (version, light) -> the sun's matrix bytes
        samples = int(min(samples, getattr(ctx, "max_samples", 0) or 0))
        self.samples = samples if samples >= 2 else 0
        # a texture, not a renderbuffer, so the VR app can hand it to the compositor
        self._resolve = ctx.framebuffer(color_attachments=[ctx.texture(self.size, 4)],
                                        depth_attachment=ctx.depth_renderbuffer(self.size))
        self._fbo = self._framebuffer(self.samples) if self.samples else self._resolve
        self.resolve_each_frame = True  # draw() ends by resolving into _resolve (see present)
        self._resolved = False
        self._present = None  # (program, vbo, vao) of present(), made on first use
        self.scene_cache = True  # keep the scene layer while the view and the blocks stay (see draw)
        self.scene_cached = False  # whether the last frame copied it instead of drawing the blocks
        self.ao_drawn = False  # whether the last frame's scene layer has AO (see ao_while_moving)
        self._scene_fbo = None  # made on first use
        self._scene_key = None
        self._last_scene_key = None
        self._bboxes: dict[int, np.ndarray] = {}  # entity -> bbox (2, 3)
        self._bounds = None  # cached scene bounds, dropped on any block change
        self._ink = StrokeInk()
        self.uploads = 0  # how many update_block calls uploaded geometry (tests check re-use)
        self.frames = 0
        self.draw_calls = 0  # GL draw calls of the last frame (tests check batching)
        self.block_draw_calls = 0  # of which block geometry (colour pass)
        self.gl_draw_ms = 0.0  # time of the last frame spent inside GL draw calls (the driver's work)
        self.last_draw_ms = 0.0
        self.camera = None  # a projection.Camera for view "camera" (the desktop and VR apps)
        self.default_view = "three_quarter"
        self.guides = None  # render_guides.Guides: drawing plane and cursor (set by an app)
        self.overlay = None  # callable(renderer) drawing 2D on top (the desktop panels)
        self.preview = None  # a preview.BlockPreview: drawn faded with its label (the desktop app)
        self._preview_vbo = None
        self._preview_vao = None
        self._preview_version = None  # the Shown.version in the preview buffer
        self._preview_vertices = 0
        self._view = None  # the last frame's view matrix (the preview label faces it)
        self._proj = None  # and its projection (the SSAO pass projects its samples)
        self._handles_vbo = self._handles_vao = None  # Move mode's handles (see _draw_handles)
        self._handles_key = None
        self._handles_count = 0

    # -- the render system's interface ----------------------------------------------------
    def update_block(self, entity: int, mesh: Mesh | None, alive: bool, wall: str = "brick", pose=None) -> None:
        """`mesh` placed, or unplaced with `pose` = (translation, yaw, pivot) (the render system's
        way: the smoothed vertex data of a moved block is then re-used, only re-placed)."""
        e = int(entity)
        self._pool.drop(e)
        self._bboxes.pop(e, None)
        self._bounds = None
        self._version += 1
        self._touched.add(e)
        if e not in self._moving:
            self._static_version += 1
        if not alive or mesh is None or not len(mesh.faces):
            return
        data = block_vertex_data(mesh, wall, pose)
        self._pool.put(e, data)
        self._bboxes[e] = np.stack([data[:, :3].min(axis=0), data[:, :3].max(axis=0)]).astype(np.float64)
        self.uploads += 1

    def _render(self, vao, mode, vertices: int, block: bool = False, first: int = 0) -> None:
        """Every draw goes through here so that tests can count draw calls."""
        if vertices <= 0:
            return
        t0 = time.perf_counter()
        vao.render(mode, vertices=vertices, first=first)
        self.gl_draw_ms += (time.perf_counter() - t0) * 1000.0
        self.draw_calls += 1
        if block:
            self.block_draw_calls += 1

    def draw(self, engine=None, view: str | None = None) -> None:
        from buildingsketch.engine.render.guides import grabbed_handles, guide_rows, selection_rows

        t0 = time.perf_counter()
        self.draw_calls = self.block_draw_calls = 0
        self.gl_draw_ms = 0.0
        view = view or self.default_view
        ctx = self.ctx
        mvp, light, ground_half, centre, eye = self._camera(view)
        lo, hi = self.bounds()
        cx, cz = centre[0], centre[2]
        h, y = ground_half, -1e-4
        lkey = (self._version, tuple(light))
        if self._light_cache is None or self._light_cache[0] != lkey:  # changes only with the blocks
            light_mvp = self._light_matrix(light, lo, hi, centre, ground_half)
            self._light_cache = (lkey, light_mvp.T.astype(np.float32).tobytes())
        light_bytes = self._light_cache[1]
        use_shadows = self.shadows and bool(self._pool.ranges)
        moving, self._touched = frozenset(self._touched), set()
        dragging = (self.shadow_split and bool(moving) and moving == self._moving
                    and 4 * len(moving) <= len(self._pool.ranges))
        if moving:  # (a frame drawn twice, a VR headset's two eyes, keeps the drag's set)
            self._moving = moving
        if use_shadows:
            key = (self._version, light_bytes)
            if key != self._shadow_key:  # idle frames reuse the map(s)
                self._depth_prog["light_mvp"].write(light_bytes)
                ctx.enable(ctx.DEPTH_TEST)
                if dragging:
                    self._shadow_maps_split(moving, light_bytes)
                else:
                    self._shadow_fbo.use()
                    self._shadow_fbo.clear(depth=1.0)
                    self._render(self._pool.vaos[1], ctx.TRIANGLES, self._pool.end)
                    self._static_key, self.shadow_split_used = None, False
                self._shadow_key = key
            self._shadow_tex.use(location=0)
            if self.shadow_split_used:
                self._moving_tex.use(location=7)

        self._fbo.use()
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.CULL_FACE)
        ctx.disable(ctx.BLEND)
        mvp_bytes = mvp.T.astype(np.float32).tobytes()  # GL wants column-major
        gp, bp = self._ground_prog, self._block_prog
        gp["mvp"].write(mvp_bytes)
        gp["light_mvp"].write(light_bytes)
        gp["step"].value = GRID_STEP
        gp["ground"].value = GROUND_RGB
        gp["grid"].value = GRID_RGB
        gp["eye"].value = tuple(float(v) for v in eye)
        # lines fade out from ~the view distance to 2.5x it: near ones crisp, far ones gone
        gp["fade_dist"].value = max(float(np.linalg.norm(np.asarray(eye) - centre)) * 2.5, 0.3)
        gp["shadows"].value = 1.0 if use_shadows else 0.0
        gp["shadow_map"].value = 0
        split = 1.0 if use_shadows and self.shadow_split_used else 0.0
        gp["split"].value, gp["shadow_moving"].value = split, 7
        bp["mvp"].write(mvp_bytes)
        bp["light_mvp"].write(light_bytes)
        bp["light_dir"].value = tuple(float(x) for x in light)
        bp["ambient"].value = 0.4
        bp["alpha"].value, bp["fade"].value = 1.0, 0.0
        bp["shadows"].value = 1.0 if use_shadows else 0.0
        bp["shadow_map"].value = 0
        bp["split"].value, bp["shadow_moving"].value = split, 7
        # The scene layer (sky, ground, blocks: colour and depth) depends only on the blocks and
        # the view. Seen unchanged two frames running (the camera is still), it is kept and
        # later frames copy it instead of drawing every block again, so an idle frame costs
        # the same with 1,000 blocks as with 10; a moving camera never pays for the copy.
        # Move mode's handles change only with the blocks and what is grabbed: part of the layer
        handles_key = None
        if engine is not None and getattr(engine.session, "mode", None) == "move":
            handles_key = (self._version, grabbed_handles(engine))
        scene_key = (self._version, mvp_bytes, light_bytes, use_shadows, float(h), float(cx), float(cz),
                     tuple(float(v) for v in eye), handles_key, self.ao, float(self.ao_radius))
        self.scene_cached = self.scene_cache and scene_key == self._scene_key
        # AO for this frame: always, or (ao_while_moving off) only once the view has held still
        use_ao = self.ao and (self.ao_while_moving or scene_key == self._last_scene_key)
        self.ao_drawn = use_ao if not self.scene_cached else self.ao_drawn
        if self.scene_cached:
            ctx.copy_framebuffer(self._fbo, self._scene_fbo)
            self._fbo.use()
        else:
            quad = np.array([[cx - h, y, cz - h], [cx + h, y, cz - h], [cx + h, y, cz + h],
                             [cx - h, y, cz - h], [cx + h, y, cz + h], [cx - h, y, cz + h]], dtype=np.float32)
            self._ground_vbo.write(np.concatenate([quad, np.tile(np.float32([0.0, 1.0, 0.0]), (6, 1))], axis=1).tobytes())
            # the AO map, and its uniforms in the scene shaders (set here: a kept scene layer
            # needs neither, and an idle frame's CPU time is the budget)
            view_bytes = self._view.T.astype(np.float32).tobytes()
            depth_far = _far_plane(self._proj)
            for prog in (gp, bp):
                prog["view"].write(view_bytes)
                prog["use_ao"].value = 1.0 if use_ao else 0.0
                prog["ao_map"].value, prog["ao_normal"].value = 2, 4
                prog["ao_scale"].value = (self._ao.size[0] / self.size[0], self._ao.size[1] / self.size[1])
                prog["ao_tol"].value = float(self.ao_radius)
                prog["depth_far"].value = depth_far
            if use_ao:
                self._ambient_occlusion(mvp_bytes, view_bytes)
                self._fbo.use()
            ctx.clear(*BACKGROUND_RGB, alpha=1.0, depth=1.0)
            self._render(self._ground_vao, ctx.TRIANGLES, 6)
            # generated meshes are checked closed, consistently wound and outward
            # (engine/validity.py), so back faces are never seen: culling them halves the
            # triangles the driver sets up
            ctx.enable(ctx.CULL_FACE)
            self._render(self._pool.vaos[0], ctx.TRIANGLES, self._pool.end, block=True)
            ctx.disable(ctx.CULL_FACE)
            if handles_key is not None:
                self._draw_handles(engine, handles_key, mvp_bytes)
            if self.scene_cache and scene_key == self._last_scene_key:
                if self._scene_fbo is None:
                    self._scene_fbo = self._framebuffer(self.samples)
                ctx.copy_framebuffer(self._scene_fbo, self._fbo)
                self._scene_key = scene_key
                self._fbo.use()
            self._last_scene_key = scene_key

        # ink, handles and cursor (opaque), then the drawing plane (translucent, no depth write)
        fill, solid = guide_rows(self.guides)
        ink = self._ink.rows(engine)
        handles = np.zeros((0, 7), dtype=np.float32)
        if self.guides is not None and self.guides.selected is not None:
            handles = selection_rows(engine, self.guides.selected)
        self._guide_prog["mvp"].write(mvp_bytes)
        opaque = np.concatenate([ink, handles, solid], axis=0)
        self._draw_guides(opaque)
        if len(fill):
            ctx.enable(ctx.BLEND)
            ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
            self._fbo.depth_mask = False  # (a framebuffer's setting: moderngl's context has none)
            self._draw_guides(fill)
            self._fbo.depth_mask = True
            ctx.disable(ctx.BLEND)
        shown = getattr(self.preview, "shown", None)
        if shown is not None:
            self._draw_preview(shown, mvp)
        if self.overlay is not None:
            self.overlay(self)
        self._resolved = False
        if self.resolve_each_frame:
            self._resolve_now()
        self.frames += 1
        self.last_draw_ms = (time.perf_counter() - t0) * 1000.0

    def _shadow_maps_split(self, moving: frozenset, light_bytes: bytes) -> None:
        """The sun's depth during a drag: the map of every block but `moving` (redrawn only when
        one of them or the light changes) and a map of the moving blocks alone (every frame)."""
        ctx, vao = self.ctx, self._pool.vaos[1]
        spans = sorted(self._pool.ranges[e] for e in moving if e in self._pool.ranges)
        skey = (moving, light_bytes, self._static_version)
        if skey != self._static_key:
            self._shadow_fbo.use()
            self._shadow_fbo.clear(depth=1.0)
            at = 0
            for s0, c in spans + [(self._pool.end, 0)]:  # the gaps between the moving blocks
                self._render(vao, ctx.TRIANGLES, s0 - at, first=at)
                at = max(at, s0 + c)
            self._static_key = skey
        if self._moving_fbo is None:
            self._moving_tex = ctx.depth_texture((SHADOW_SIZE, SHADOW_SIZE))
            self._moving_tex.compare_func = "<="
            self._moving_tex.filter = (ctx.LINEAR, ctx.LINEAR)
            self._moving_tex.repeat_x = self._moving_tex.repeat_y = False
            self._moving_fbo = ctx.framebuffer(depth_attachment=self._moving_tex)
        self._moving_fbo.use()
        self._moving_fbo.clear(depth=1.0)
        for s0, c in spans:
            self._render(vao, ctx.TRIANGLES, c, first=s0)
        self.shadow_split_used = True

    def _ambient_occlusion(self, mvp_bytes: bytes, view_bytes: bytes) -> None:
        """The AO map of this view, left bound to texture unit 2 (and the pre-pass's normals to
        unit 4): the pre-pass (blocks and ground: view distances and normals, half resolution),
        the classify pass, SSAO where it says, then the blur."""
        ctx, ao, P = self.ctx, self._ao, self._proj
        far = _far_plane(P)
        ao.gbuf_fbo.use()
        ao.gbuf_fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)  # all 0: sky
        ao.gbuf_prog["mvp"].write(mvp_bytes)
        ao.gbuf_prog["view"].write(view_bytes)
        ao.gbuf_prog["depth_far"].value = far
        self._render(self._ground_gbuf_vao, ctx.TRIANGLES, 6)
        ctx.enable(ctx.CULL_FACE)
        self._render(self._pool.vaos[2], ctx.TRIANGLES, self._pool.end)
        ctx.disable(ctx.CULL_FACE)

        ao.dist.use(location=3)
        ao.normal.use(location=4)
        ao.noise.use(location=5)
        # view_pos's texel-to-ray map: the projection's x and y rows inverted at texel centres
        # (x_ndc = (k + 0.5) * 2 / size - 1), for a perspective (possibly off-centre, as a VR
        # eye's: x = d * (x_ndc + P[0, 2]) / P[0, 0] at view distance d) or an orthographic one
        ortho = abs(P[3, 3] - 1.0) < 1e-9
        size = np.array(ao.size, dtype=np.float64)
        scale = P[[0, 1], [0, 1]]
        ray_a = 2.0 / size / scale
        ray_b = (1.0 / size - 1.0 + (-P[[0, 1], 3] if ortho else P[[0, 1], 2])) / scale
        sp = ao.ssao_prog
        sp["noise_tex"].value = 5
        sp["power"].value = AO_POWER
        for prog in (ao.classify_prog, sp):
            prog["depth_tex"].value, prog["normal_tex"].value = 3, 4
            prog["depth_far"].value = far
            prog["proj"].write(P.T.astype(np.float32).tobytes())
            prog["radius"].value = float(self.ao_radius)
            prog["bias"].value = float(self.ao_radius) * 0.03
            prog["ortho"].value = 1.0 if ortho else 0.0
            prog["ray_a"].value, prog["ray_b"].value = tuple(map(float, ray_a)), tuple(map(float, ray_b))
        ao.raw_fbo.use()
        ctx.depth_func = "1"  # the classify pass writes every texel's mask
        self._render(ao.classify_vao, ctx.TRIANGLES, 3)
        ctx.depth_func = "<"  # the kernel runs where the mask is 1 (its triangle is at depth 0.5)
        ao.raw_fbo.depth_mask = False
        self._render(ao.ssao_vao, ctx.TRIANGLES, 3)
        ao.raw_fbo.depth_mask = True

        ctx.disable(ctx.DEPTH_TEST)
        bl = ao.blur_prog
        bl["ao_tex"].value, bl["normal_tex"].value = 6, 4
        bl["ao_tol"].value = float(self.ao_radius)
        bl["depth_far"].value = far
        for src, dst, step in ((ao.raw, ao.across_fbo, (1, 0)), (ao.across, ao.result_fbo, (0, 1))):
            src.use(location=6)
            bl["dir"].value = step
            dst.use()
            self._render(ao.blur_vao, ctx.TRIANGLES, 3)
        ao.result.use(location=2)
        ctx.enable(ctx.DEPTH_TEST)

    def _draw_handles(self, engine, key, mvp_bytes: bytes) -> None:
        """Move mode's handles, from their own buffer, rebuilt and uploaded only when the blocks
        or the grabbed handle change (1,000 blocks' handles are 336,000 vertices)."""
        from buildingsketch.engine.render.guides import handle_rows

        ctx = self.ctx
        if key != self._handles_key:
            rows = handle_rows(engine, grabbed=key[1])
            data = np.ascontiguousarray(rows, dtype=np.float32).tobytes()
            if self._handles_vbo is None:
                self._handles_vbo = ctx.buffer(reserve=max(len(data), 1 << 16), dynamic=True)
                self._handles_vao = ctx.vertex_array(self._guide_prog, [(self._handles_vbo, "3f 4f", "in_pos", "in_color")])
            elif len(data) > self._handles_vbo.size:
                self._handles_vbo.orphan(len(data) * 2)
            if data:
                self._handles_vbo.write(data)
            self._handles_count, self._handles_key = len(rows), key
        if self._handles_count:
            self._guide_prog["mvp"].write(mvp_bytes)
            self._render(self._handles_vao, ctx.TRIANGLES, self._handles_count)

    def _framebuffer(self, samples: int):
        """A colour texture (multisampled: `present` averages its samples in a shader) and a
        depth buffer of this size."""
        ctx = self.ctx
        return ctx.framebuffer(color_attachments=[ctx.texture(self.size, 4, samples=samples)],
                               depth_attachment=ctx.depth_renderbuffer(self.size, samples=samples))

    def _resolve_now(self) -> None:
        if self._fbo is not self._resolve:
            self.ctx.copy_framebuffer(self._resolve, self._fbo)
        self._resolved = True

    def present(self, target) -> None:
        """Put the last frame into `target` (a window's framebuffer, the size of this one) with
        one full-screen shader pass that averages the samples. On Mesa llvmpipe under Xvfb that
        is about a third of the cost of the blit resolve plus a copy to the window (the window's
        pixel format takes the blit's slow path). An app that presents this way sets
        `resolve_each_frame = False`; `read_image` then resolves on demand."""
        ctx = self.ctx
        if self._present is None:
            ms = bool(self.samples)
            fs = _PRESENT_MS_FS.replace("SAMPLES", str(self.samples)) if ms else _PRESENT_FS
            prog = ctx.program(vertex_shader=_PRESENT_VS, fragment_shader=fs)
            vbo = ctx.buffer(np.array([-1.0, -1.0, 3.0, -1.0, -1.0, 3.0], dtype=np.float32).tobytes())
            self._present = (prog, vbo, ctx.vertex_array(prog, [(vbo, "2f", "in_pos")]))
        prog, _, vao = self._present
        target.use()
        ctx.disable(ctx.DEPTH_TEST)
        ctx.disable(ctx.BLEND)
        self._fbo.color_attachments[0].use(location=1)
        prog["tex"].value = 1
        vao.render(ctx.TRIANGLES, vertices=3)
        ctx.enable(ctx.DEPTH_TEST)

    def _draw_preview(self, shown, mvp: np.ndarray) -> None:
        """The live preview: the block faded and translucent (a depth-only pass first, so only
        its nearest surface is blended, once), then its label on a card above it, on top of
        everything (the label must read even where a block stands in front)."""
        from buildingsketch.engine.render.guides import text_rows

        ctx = self.ctx
        if self._preview_version != shown.version:
            data = block_vertex_data(shown.mesh, shown.wall) if len(shown.mesh.faces) else np.zeros((0, BLOCK_FLOATS), np.float32)
            raw = data.tobytes()
            if self._preview_vbo is None:
                self._preview_vbo = ctx.buffer(reserve=max(len(raw), 1 << 16), dynamic=True)
                self._preview_vao = ctx.vertex_array(self._block_prog, [(self._preview_vbo, "3f 3f 3f", "in_pos", "in_normal", "in_color")])
            elif len(raw) > self._preview_vbo.size:
                self._preview_vbo.orphan(len(raw) * 2)
            if raw:
                self._preview_vbo.write(raw)
            self._preview_vertices, self._preview_version = len(data), shown.version
        bp = self._block_prog
        if self._preview_vertices:
            ctx.enable(ctx.CULL_FACE)
            ctx.enable(ctx.BLEND)
            # depth only: blending (0, 1) keeps every colour (moderngl's colour mask is not
            # applied to a texture-backed framebuffer here)
            ctx.blend_func = ctx.ZERO, ctx.ONE
            self._render(self._preview_vao, ctx.TRIANGLES, self._preview_vertices)
            ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
            ctx.depth_func = "<="
            self._fbo.depth_mask = False
            bp["alpha"].value, bp["fade"].value = PREVIEW_ALPHA, PREVIEW_FADE
            bp["use_ao"].value = 0.0  # the AO map is of the scene behind it
            self._render(self._preview_vao, ctx.TRIANGLES, self._preview_vertices)
            bp["alpha"].value, bp["fade"].value = 1.0, 0.0
            bp["use_ao"].value = 1.0 if self.ao_drawn else 0.0
            self._fbo.depth_mask = True
            ctx.depth_func = "<"
            ctx.disable(ctx.BLEND)
            ctx.disable(ctx.CULL_FACE)
        # the label: a constant size on screen, whatever the distance (3 screen pixels a font pixel)
        anchor = shown.anchor()
        inv = np.linalg.inv(self._view) if self._view is not None else np.eye(4)
        right, up = inv[:3, 0], inv[:3, 1]
        a = mvp @ np.append(anchor, 1.0)
        b = mvp @ np.append(anchor + up * 0.01, 1.0)
        if a[3] <= 1e-9 or b[3] <= 1e-9:
            return  # behind the eye
        dy = abs(b[1] / b[3] - a[1] / a[3]) * 0.5 * self.size[1]  # screen pixels per centimetre
        m_per_px = 0.01 / max(dy, 1e-6)
        # lift the card clear of the block's top (its far corners are higher on the screen than
        # the anchor) so it never hides the ink and the pen there: 6 px above the highest corner
        lo, hi = shown.mesh.bbox()
        corners = np.array([[x, hi[1], z, 1.0] for x in (lo[0], hi[0]) for z in (lo[2], hi[2])]) @ mvp.T
        ys = corners[:, 1] / np.where(corners[:, 3] > 1e-9, corners[:, 3], np.nan)
        if np.isfinite(ys).any():
            lift = (np.nanmax(ys) - a[1] / a[3]) * 0.5 * self.size[1] + 6.0
            anchor = anchor + up * max(lift, 0.0) * m_per_px
        rows = text_rows(shown.text, anchor, right, up, 3.0 * m_per_px)
        ctx.disable(ctx.DEPTH_TEST)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        self._draw_guides(rows)
        ctx.disable(ctx.BLEND)
        ctx.enable(ctx.DEPTH_TEST)

    def _draw_guides(self, rows: np.ndarray) -> None:
        if not len(rows):
            return
        data = np.ascontiguousarray(rows, dtype=np.float32).tobytes()
        if len(data) > self._guide_vbo.size:
            self._guide_vbo.orphan(max(len(data), self._guide_vbo.size * 2))
        self._guide_vbo.write(data)
        self._render(self._guide_vao, self.ctx.TRIANGLES, len(rows))

    @staticmethod
    def _light_matrix(light, lo, hi, centre, ground_half) -> np.ndarray:
        """The sun's orthographic view of the blocks (the shadow map's camera)."""
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 0.05) * 1.2
        target = np.array([centre[0], (lo[1] + hi[1]) / 2.0, centre[2]])
        eye = target + np.asarray(light) * radius * 3.0
        up = (0.0, 1.0, 0.0) if abs(light[1]) < 0.99 else (0.0, 0.0, -1.0)
        return orthographic(radius, 1.0, radius * 0.5, radius * 6.0) @ look_at(eye, target, up)

    # -- pictures ----------------------------------------------------------------------------
    def read_image(self):
        """The last frame as an opaque RGBA Pillow image, top row first."""
        from PIL import Image

        if not self._resolved:
            self._resolve_now()
        w, h = self.size
        raw = self._resolve.read(components=4, alignment=1)
        img = np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 4)[::-1].copy()  # GL rows are bottom-up
        img[..., 3] = 255
        return Image.fromarray(img, "RGBA")

    def render_png(self, engine, view: str = "three_quarter") -> bytes:
        self.draw(engine, view=view)
        buf = io.BytesIO()
        self.read_image().save(buf, format="PNG")
        return buf.getvalue()

    def release(self) -> None:
        self._pool.release()
        if self._preview_vbo is not None:
            self._preview_vao.release()
            self._preview_vbo.release()
        if self._present is not None:
            for obj in self._present[::-1]:
                obj.release()
        if self._handles_vbo is not None:
            self._handles_vao.release()
            self._handles_vbo.release()
        close = getattr(self.preview, "close", None)
        if close is not None:
            close()
        self._ground_gbuf_vao.release()
        self._ao.release()
        if self._moving_fbo is not None:
            self._moving_fbo.release()
            self._moving_tex.release()
        for obj in (self._ground_vao, self._ground_vbo, self._guide_vao, self._guide_vbo, self._block_prog,
                    self._ground_prog, self._guide_prog, self._depth_prog, self._shadow_fbo, self._shadow_tex):
            obj.release()
        fbos = {id(self._fbo): self._fbo, id(self._resolve): self._resolve}
        if self._scene_fbo is not None:
            fbos[id(self._scene_fbo)] = self._scene_fbo
        for fbo in fbos.values():
            for att in list(fbo.color_attachments) + [fbo.depth_attachment]:
                if att is not None:
                    att.release()
            fbo.release()

    @property
    def block_ids(self) -> list[int]:
        return list(self._pool.ranges)

    # -- internals ---------------------------------------------------------------------------
    def bounds(self) -> np.ndarray:
        if self._bounds is not None:
            return self._bounds
        if not self._bboxes:
            b = np.array([[-0.15, 0.0, -0.15], [0.15, 0.1, 0.15]])
        else:
            bbs = np.stack(list(self._bboxes.values()))
            lo, hi = bbs[:, 0].min(axis=0), bbs[:, 1].max(axis=0)
            lo[1] = min(lo[1], 0.0)
            b = np.stack([lo, hi])
        self._bounds = b
        return b

    def _camera(self, view: str):
        light = np.array([0.4, 0.75, 0.55])  # from above, over the 3/4 camera's right shoulder
        light = light / np.linalg.norm(light)
        if self.camera is not None and view == "camera":
            lo, hi = self.bounds()
            centre = (lo + hi) / 2.0
            eye = self.camera.eye
            self._view, self._proj = self.camera.view, self.camera.proj
            return self.camera.proj @ self.camera.view, light, max(2.0, float(np.abs(eye).max()) * 3), centre, eye
        lo, hi = self.bounds()
        centre = (lo + hi) / 2.0
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 0.03)
        w, h = self.size
        aspect = w / h
        ground_half = max(4.0 * radius, 0.5)
        if view == "top":
            eye = centre + np.array([0.0, radius * 4.0 + 1.0, 0.0])
            viewm = look_at(eye, centre, (0.0, 0.0, -1.0))  # plan view: +x right, -z up
            half_h = radius * 1.1 * max(1.0, 1.0 / aspect)
            proj = orthographic(half_h, aspect, 0.01, radius * 8.0 + 2.0)
        elif view == "three_quarter":
            az, el = np.radians(35.0), np.radians(28.0)
            d = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
            fovy = np.radians(35.0)
            fov_min = min(fovy, 2 * np.arctan(np.tan(fovy / 2) * aspect))
            dist = radius / np.sin(fov_min / 2.0) * 1.05
            eye = centre + d * dist
            viewm = look_at(eye, centre, (0.0, 1.0, 0.0))
            near = max(dist - 2.0 * radius, dist * 0.02)
            proj = perspective(np.degrees(fovy), aspect, near, dist + ground_half * 2.0)
        else:
            raise ValueError(f"unknown view {view!r} (three_quarter or top)")
        self._view, self._proj = viewm, proj
        return proj @ viewm, light, ground_half, centre, eye


def render_pngs(engine, out_dir, size: tuple[int, int] = DEFAULT_SIZE, top: bool = True, ao: bool = True) -> list[str]:
    """Render the engine's alive blocks to `render.png` (and `render_top.png`) in `out_dir`;
    returns the file names written. Raises RuntimeError when no EGL context can be made."""
    from buildingsketch.components import Transform
    from buildingsketch.engine.io.atomic import write_atomic
    from buildingsketch.engine.placement import pose

    r = Renderer(size, ao=ao)
    try:
        for e, p in engine.blocks():
            r.update_block(e, p.mesh, True, wall=wall_kind(p.appearance), pose=pose(p, engine.component(e, Transform)))
        names = [("render.png", "three_quarter")] + ([("render_top.png", "top")] if top else [])
        written = []
        for name, view in names:
            write_atomic(os.path.join(os.fspath(out_dir), name), r.render_png(engine, view))
            written.append(name)
        return written
    finally:
        r.release()

#define GL_GLEXT_PROTOTYPES
#include <GL/glcorearb.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <cmath>
#include <cstddef>

#include "animator/render/renderer.hpp"
#include "common/error.hpp"

namespace animator::render {
namespace {
constexpr int kMaxJoints = 64;  // the shader's joint array (uJoint[64] below)
static_assert(motion::kBoneCount <= kMaxJoints, "the shader's joint array is too small for the rig");
using Eigen::Matrix4f;
using Eigen::Vector3f;

const char* kVertex = R"(#version 330 core
layout(location = 0) in vec3 aPos;
layout(location = 1) in vec3 aNormal;
layout(location = 2) in uvec4 aJoints;
layout(location = 3) in vec4 aWeights;
layout(std140) uniform Joints { mat4 uJoint[64]; };
uniform mat4 uViewProj;
uniform mat4 uModel;
uniform mat4 uLightViewProj;
uniform int uSkinned;
out vec3 vNormal;
out vec3 vWorld;
out vec4 vLight;
void main() {
  mat4 skin = mat4(1.0);
  if (uSkinned == 1)
    skin = aWeights.x * uJoint[aJoints.x] + aWeights.y * uJoint[aJoints.y] +
           aWeights.z * uJoint[aJoints.z] + aWeights.w * uJoint[aJoints.w];
  vec4 w = uModel * skin * vec4(aPos, 1.0);
  vWorld = w.xyz;
  vNormal = mat3(uModel * skin) * aNormal;
  vLight = uLightViewProj * w;
  gl_Position = uViewProj * w;
}
)";
// The shadow pass writes depth only.
const char* kDepthFragment = R"(#version 330 core
void main() {}
)";
// Materials (uMaterial): 0 plain, 1 skin, 2 hair, 3 cloth, 4 varnished wood, 5 lacquer, 6 stage
// boards, 7 curtain velvet, 8 ivory, 9 brass, 10 the old checkerboard, 11 eye (glossy).
const char* kFragment = R"(
in vec3 vNormal;
in vec3 vWorld;
in vec4 vLight;
uniform vec4 uColor;
uniform vec3 uEye;
uniform int uMaterial;
uniform float uShadowTexel;
uniform sampler2DShadow uShadowMap;
uniform vec3 uKeyPos;
uniform vec3 uKeyDir;
out vec4 frag;
float hash(vec2 p) { return fract(sin(dot(p, vec2(127.1, 311.7))) * 43758.5453); }
float lit() {
#if SHADOW_TAPS == 0
  return 1.0;
#else
  vec3 p = vLight.xyz / vLight.w * 0.5 + 0.5;
  if (p.x <= 0.0 || p.x >= 1.0 || p.y <= 0.0 || p.y >= 1.0 || p.z >= 1.0) return 1.0;
  p.z -= 0.0008;
  float s = 0.0;
#if SHADOW_TAPS == 1
  s = texture(uShadowMap, p);
#elif SHADOW_TAPS == 4
  for (int i = 0; i < 4; ++i) {
    vec2 o = vec2((i & 1) == 1 ? 0.75 : -0.75, i >= 2 ? 0.75 : -0.75) * uShadowTexel * 1.5;
    s += texture(uShadowMap, vec3(p.xy + o, p.z));
  }
  s /= 4.0;
#else
  for (int y = -1; y <= 1; ++y)
    for (int x = -1; x <= 1; ++x) s += texture(uShadowMap, vec3(p.xy + vec2(x, y) * uShadowTexel * 1.6, p.z));
  s /= 9.0;
#endif
  return s;
#endif
}
void main() {
  vec3 n = normalize(vNormal);
  if (!gl_FrontFacing) n = -n;
  vec3 v = normalize(uEye - vWorld);
  vec3 base = uColor.rgb;
  float specPower = 24.0, specStrength = 0.12, wrap = 0.0, sheen = 0.0;
  if (uMaterial == 1) { wrap = 0.5; specPower = 18.0; specStrength = 0.08; }
  else if (uMaterial == 2) { specPower = 40.0; specStrength = 0.18; }
  else if (uMaterial == 3) { specPower = 8.0; specStrength = 0.03; sheen = 0.12; }
  else if (uMaterial == 4) { specPower = 70.0; specStrength = 0.45; }
  else if (uMaterial == 5) { specPower = 120.0; specStrength = 0.9; }
  else if (uMaterial == 6) {
    // Boards 16 cm wide running toward the audience, each of lengths that end at random.
    float w = 0.16, len = 2.4;
    float id = floor(vWorld.x / w);
    float off = hash(vec2(id, 3.1)) * len;
    float seg = floor((vWorld.z + off) / len);
    float h = hash(vec2(id, seg));
    base = mix(vec3(0.25, 0.15, 0.08), vec3(0.40, 0.26, 0.14), h);
#if DETAIL
    base *= 0.88 + 0.12 * sin(vWorld.x * 90.0 + 3.0 * sin(vWorld.z * 2.5 + h * 6.3));
#endif
    vec2 f = vec2(fract(vWorld.x / w) * w, fract((vWorld.z + off) / len) * len);
    vec2 e = min(f, vec2(w, len) - f);
    vec2 fw = max(fwidth(vec2(vWorld.x, vWorld.z)), vec2(1e-4));
    float seam = smoothstep(0.0, 1.0, min(e.x / (fw.x + 0.002), e.y / (fw.y + 0.002)));
    base *= mix(0.45, 1.0, seam);
    specPower = 40.0; specStrength = 0.25;
  }
  else if (uMaterial == 7) { specPower = 6.0; specStrength = 0.02; sheen = 0.25; }
  else if (uMaterial == 8) { specPower = 50.0; specStrength = 0.3; }
  else if (uMaterial == 9) { specPower = 60.0; specStrength = 0.8; }
  else if (uMaterial == 10) {
    float c = mod(floor(vWorld.x * 2.0) + floor(vWorld.z * 2.0), 2.0);
    base = mix(vec3(0.20, 0.17, 0.14), vec3(0.26, 0.22, 0.18), c);
  }
  else if (uMaterial == 11) { specPower = 200.0; specStrength = 1.0; }
  // The key: a warm spot from the performer's left (the audience's right), above, with its shadow.
  vec3 l = normalize(uKeyPos - vWorld);
  float cone = smoothstep(0.895, 0.97, dot(-l, uKeyDir));
  float shade = lit();
  float ndl = dot(n, l);
  float diffuse = max((ndl + wrap) / (1.0 + wrap), 0.0);
  vec3 key = vec3(1.0, 0.90, 0.76) * 1.05 * cone * shade;
  // The fill: cool, soft, from the other side. The rim: from behind and above.
  vec3 fillDir = normalize(vec3(-0.8, 0.45, 0.5));
  vec3 fill = vec3(0.34, 0.38, 0.48) * 0.42 * max((dot(n, fillDir) + 0.3) / 1.3, 0.0);
  vec3 rimDir = normalize(vec3(-0.35, 0.75, -1.0));
  float facing = 1.0 - max(dot(n, v), 0.0);
#if DETAIL
  // The back light outlines the player and the piano (softly on skin and hair), not the stage.
  float rimOn = uMaterial == 6 || uMaterial == 7 ? 0.0 : uMaterial == 1 || uMaterial == 2 ? 0.3 : 1.0;
#else
  float rimOn = 0.0;
#endif
  float facing3 = facing * facing * facing;
  vec3 rim = rimOn * vec3(0.85, 0.88, 1.0) * 0.45 * facing3 * facing * max(dot(n, rimDir), 0.0);
  vec3 ambient = mix(vec3(0.045, 0.04, 0.036), vec3(0.085, 0.088, 0.10), n.y * 0.5 + 0.5);
  float spec = pow(max(dot(n, normalize(l + v)), 0.0), specPower) * specStrength * (specPower + 8.0) / 32.0;
  vec3 specColor = uMaterial == 9 ? base : vec3(1.0);
  vec3 c = base * (ambient + key * diffuse + fill) + specColor * key * spec * step(0.0, ndl) + rim * (0.35 + 0.65 * base) +
           base * sheen * facing3 * 0.6;
  // The hall beyond the light: the floor falls off into the dark away from the spot.
  if (uMaterial == 6 || uMaterial == 10) c *= clamp(1.3 - length(vWorld.xz - vec2(-0.4, -0.5)) * 0.2, 0.2, 1.0);
  // Linear up to 0.8, then a soft shoulder toward 1 instead of a clip.
  vec3 over = max(c - vec3(0.8), vec3(0.0)) * 5.0;
  c = min(c, vec3(0.8)) + 0.2 * over / (vec3(1.0) + over);
  frag = vec4(sqrt(c), 1.0);  // display gamma (2.0: a square root is far cheaper on llvmpipe than pow)
}
)";

int materialId(const std::string& m) {
  if (m == "skin") return 1;
  if (m == "hair" || m == "brows") return 2;
  if (m == "shirt" || m == "trousers" || m == "cloth" || m == "coat" || m == "bowhair" || m == "waistcoat") return 3;
  if (m == "wood" || m == "bow") return 4;
  if (m == "frog" || m == "lacquer" || m == "shoes") return 5;
  if (m == "floor") return 6;
  if (m == "curtain") return 7;
  if (m == "ivory" || m == "eyewhite") return 8;
  if (m == "brass") return 9;
  if (m == "eye") return 11;
  return 0;
}

struct GpuVertex {
  float p[3], n[3];
  std::uint16_t j[4];
  float w[4];
};
struct Mesh {
  GLuint vao = 0, vbo = 0, ebo = 0;
  GLsizei count = 0;
  std::array<float, 4> color{};
  int material = 0;
};

GLuint compile(GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    throw duet::Error(std::string("renderer: shader does not compile: ") + log);
  }
  return s;
}

Mesh upload(const avatar::Primitive& p) {
  std::vector<GpuVertex> v(p.vertices.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& s = p.vertices[i];
    for (int c = 0; c < 3; ++c) {
      v[i].p[c] = s.position[c];
      v[i].n[c] = s.normal[c];
    }
    for (int k = 0; k < 4; ++k) {
      v[i].j[k] = s.joints[static_cast<std::size_t>(k)];
      v[i].w[k] = s.weights[static_cast<std::size_t>(k)];
    }
  }
  Mesh m;
  m.color = p.color;
  m.material = materialId(p.material);
  m.count = static_cast<GLsizei>(p.indices.size());
  glGenVertexArrays(1, &m.vao);
  glBindVertexArray(m.vao);
  glGenBuffers(1, &m.vbo);
  glBindBuffer(GL_ARRAY_BUFFER, m.vbo);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.size() * sizeof(GpuVertex)), v.data(), GL_STATIC_DRAW);
  glGenBuffers(1, &m.ebo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(p.indices.size() * 4), p.indices.data(), GL_STATIC_DRAW);
  const auto stride = static_cast<GLsizei>(sizeof(GpuVertex));
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(offsetof(GpuVertex, p)));
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(offsetof(GpuVertex, n)));
  glEnableVertexAttribArray(2);
  glVertexAttribIPointer(2, 4, GL_UNSIGNED_SHORT, stride, reinterpret_cast<void*>(offsetof(GpuVertex, j)));
  glEnableVertexAttribArray(3);
  glVertexAttribPointer(3, 4, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(offsetof(GpuVertex, w)));
  glBindVertexArray(0);
  return m;
}

Matrix4f lookAt(const Vector3f& eye, const Vector3f& at, const Vector3f& up) {
  const Vector3f f = (at - eye).normalized(), s = f.cross(up).normalized(), u = s.cross(f);
  Matrix4f m = Matrix4f::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(eye);
  m(1, 3) = -u.dot(eye);
  m(2, 3) = f.dot(eye);
  return m;
}
Matrix4f perspective(float fovY, float aspect, float n, float f) {
  const float t = 1.0f / std::tan(fovY / 2);
  Matrix4f m = Matrix4f::Zero();
  m(0, 0) = t / aspect;
  m(1, 1) = t;
  m(2, 2) = (f + n) / (n - f);
  m(2, 3) = 2 * f * n / (n - f);
  m(3, 2) = -1;
  return m;
}

struct Program {
  GLuint id = 0;
  GLint viewProj = -1, model = -1, lightViewProj = -1, skinned = -1, color = -1, eye = -1, material = -1, shadowTexel = -1,
        shadowMap = -1, keyPos = -1, keyDir = -1;
};

Program link(const char* vertex, const char* fragment) {
  const GLuint vs = compile(GL_VERTEX_SHADER, vertex), fs = compile(GL_FRAGMENT_SHADER, fragment);
  Program p;
  p.id = glCreateProgram();
  glAttachShader(p.id, vs);
  glAttachShader(p.id, fs);
  glLinkProgram(p.id);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(p.id, GL_LINK_STATUS, &ok);
  if (!ok) throw duet::Error("renderer: shader program does not link");
  auto at = [&](const char* name) { return glGetUniformLocation(p.id, name); };
  p.viewProj = at("uViewProj");
  p.model = at("uModel");
  p.lightViewProj = at("uLightViewProj");
  p.skinned = at("uSkinned");
  p.color = at("uColor");
  p.eye = at("uEye");
  p.material = at("uMaterial");
  p.shadowTexel = at("uShadowTexel");
  p.shadowMap = at("uShadowMap");
  p.keyPos = at("uKeyPos");
  p.keyDir = at("uKeyDir");
  glUniformBlockBinding(p.id, glGetUniformBlockIndex(p.id, "Joints"), 0);
  return p;
}

// The key light: a spot from the performer's left (the audience's right), above the stage, aimed at the player and the
// piano; its shadow map is a perspective view from it.
const Vector3f kKeyPos(2.6f, 4.0f, 4.0f);
const Vector3f kKeyTarget(-0.35f, 0.9f, -0.6f);
}  // namespace

struct Renderer::Gl {
  GLFWwindow* window = nullptr;
  Program shade, depthOnly;
  GLuint ubo = 0;
  GLuint fbo = 0, color = 0, depth = 0;           // the resolved frame (read back, blitted to the window)
  GLuint msFbo = 0, msColor = 0, msDepth = 0;     // multisampled, when MSAA is on
  GLuint outFbo = 0, outColor = 0, outDepth = 0;  // width x height, when the internal size is smaller
  GLuint shadowFbo = 0, shadowTex = 0;
  std::vector<Mesh> body, violin, bow, props;
  Matrix4f lightViewProj = Matrix4f::Identity();
  CameraShot camera;
  std::vector<std::uint8_t> readBack;  // GL's bottom-up rows, reused frame after frame
};

Renderer::Renderer(const RendererConfig& cfg, const avatar::Avatar& avatar)
    : m_cfg(cfg), m_settings(settingsFor(qualityByName(cfg.stage.quality))), m_avatar(avatar), m_gl(std::make_unique<Gl>()) {
  if (!glfwInit()) {
    const char* why = nullptr;
    glfwGetError(&why);
    throw duet::Error(std::string("renderer: no display for OpenGL (set DISPLAY, or run under xvfb-run -a)") +
                      (why ? std::string(": ") + why : std::string()));
  }
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_VISIBLE, cfg.window ? GLFW_TRUE : GLFW_FALSE);
  m_gl->window = glfwCreateWindow(cfg.window ? cfg.width : 64, cfg.window ? cfg.height : 64, cfg.title.c_str(), nullptr, nullptr);
  if (!m_gl->window) {
    glfwTerminate();
    throw duet::Error("renderer: cannot create an OpenGL 3.3 core context (is Mesa installed?)");
  }
  glfwMakeContextCurrent(m_gl->window);
  glfwSwapInterval(cfg.vsync ? 1 : 0);
  auto& g = *m_gl;
  g.camera = {cfg.eye, cfg.target, cfg.fovDegrees};
  // The fragment shader is compiled for the quality: no shadow code at all without shadows.
  const std::string fragment = "#version 330 core\n#define SHADOW_TAPS " +
                               std::to_string(m_settings.shadowMapSize > 0 ? m_settings.shadowTaps : 0) + "\n#define DETAIL " +
                               (m_settings.detail ? "1" : "0") + "\n" + kFragment;
  g.shade = link(kVertex, fragment.c_str());
  g.depthOnly = link(kVertex, kDepthFragment);
  glGenBuffers(1, &g.ubo);
  glBindBuffer(GL_UNIFORM_BUFFER, g.ubo);
  glBufferData(GL_UNIFORM_BUFFER, kMaxJoints * 64, nullptr, GL_DYNAMIC_DRAW);
  glBindBufferBase(GL_UNIFORM_BUFFER, 0, g.ubo);
  // The off-screen target, exactly the requested size; a multisampled one in front of it.
  // `low` draws the stage window at a lower internal resolution, scaled up by the blit.
  m_iw = std::max(16, static_cast<int>(std::lround(cfg.width * m_settings.renderScale)));
  m_ih = std::max(16, static_cast<int>(std::lround(cfg.height * m_settings.renderScale)));
  auto target = [&](GLuint& fbo, GLuint& color, GLuint& depth, int samples, int width, int height) {
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glGenRenderbuffers(1, &color);
    glBindRenderbuffer(GL_RENDERBUFFER, color);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, color);
    glGenRenderbuffers(1, &depth);
    glBindRenderbuffer(GL_RENDERBUFFER, depth);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24, width, height);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw duet::Error("renderer: the off-screen framebuffer is incomplete");
  };
  target(g.fbo, g.color, g.depth, 0, m_iw, m_ih);
  if (m_iw != cfg.width || m_ih != cfg.height) target(g.outFbo, g.outColor, g.outDepth, 0, cfg.width, cfg.height);
  GLint maxSamples = 0;
  glGetIntegerv(GL_MAX_SAMPLES, &maxSamples);
  m_settings.msaaSamples = std::min(m_settings.msaaSamples, static_cast<int>(maxSamples));
  if (m_settings.msaaSamples > 1) target(g.msFbo, g.msColor, g.msDepth, m_settings.msaaSamples, m_iw, m_ih);
  else m_settings.msaaSamples = 0;
  // The key light's shadow map: a depth texture compared in the lookup (filtered: 2x2 per tap).
  if (m_settings.shadowMapSize > 0) {
    glGenTextures(1, &g.shadowTex);
    glBindTexture(GL_TEXTURE_2D, g.shadowTex);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT24, m_settings.shadowMapSize, m_settings.shadowMapSize, 0, GL_DEPTH_COMPONENT,
                 GL_FLOAT, nullptr);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_MODE, GL_COMPARE_REF_TO_TEXTURE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_COMPARE_FUNC, GL_LEQUAL);
    glGenFramebuffers(1, &g.shadowFbo);
    glBindFramebuffer(GL_FRAMEBUFFER, g.shadowFbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, g.shadowTex, 0);
    glDrawBuffer(GL_NONE);
    glReadBuffer(GL_NONE);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw duet::Error("renderer: the shadow map's framebuffer is incomplete");
    g.lightViewProj = perspective(static_cast<float>(46 * M_PI / 180), 1.0f, 2.0f, 14.0f) * lookAt(kKeyPos, kKeyTarget, Vector3f::UnitY());
  } else {
    m_settings.shadowTaps = 0;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  for (const auto& p : avatar.body) g.body.push_back(upload(p));
  for (const auto& p : avatar.violin) g.violin.push_back(upload(p));
  for (const auto& p : avatar.bow) g.bow.push_back(upload(p));
  for (const auto& p : makeStageProps(cfg.stage)) g.props.push_back(upload(p));
  if (!cfg.stage.stage) {
    avatar::Primitive floor{"checker", {1, 1, 1, 1}, {}, {}};
    for (int i = 0; i < 4; ++i) {
      avatar::Vertex v;
      v.position = Vector3f(i % 2 ? 6.0f : -6.0f, 0.0f, i / 2 ? 6.0f : -6.0f);
      v.normal = Vector3f::UnitY();
      v.weights = {1, 0, 0, 0};
      floor.vertices.push_back(v);
    }
    floor.indices = {0, 2, 1, 1, 2, 3};
    g.props.push_back(upload(floor));
    g.props.back().material = 10;
  }
}

Renderer::~Renderer() {
  if (!m_gl || !m_gl->window) return;
  glfwMakeContextCurrent(m_gl->window);
  for (auto* list : {&m_gl->body, &m_gl->violin, &m_gl->bow, &m_gl->props})
    for (auto& m : *list) {
      glDeleteVertexArrays(1, &m.vao);
      glDeleteBuffers(1, &m.vbo);
      glDeleteBuffers(1, &m.ebo);
    }
  glfwDestroyWindow(m_gl->window);
  glfwTerminate();
}

std::string Renderer::glRenderer() const {
  return std::string(reinterpret_cast<const char*>(glGetString(GL_VERSION))) + " | " +
         reinterpret_cast<const char*>(glGetString(GL_RENDERER));
}

void Renderer::setCamera(const CameraShot& shot) { m_gl->camera = shot; }

void Renderer::draw(const motion::RigPose& pose, const motion::InstrumentPose& inst) {
  auto& g = *m_gl;
  glfwMakeContextCurrent(g.window);
  // Joint matrices: head * rotation * (v - rest).
  std::array<Matrix4f, kMaxJoints> joints;
  for (auto& j : joints) j.setIdentity();
  for (int b = 0; b < motion::kBoneCount; ++b) {
    Eigen::Affine3d a = Eigen::Translation3d(pose.head[static_cast<std::size_t>(b)]) *
                        pose.rotation[static_cast<std::size_t>(b)] *
                        Eigen::Translation3d(-m_avatar.rig.rest[static_cast<std::size_t>(b)]);
    joints[static_cast<std::size_t>(b)] = a.matrix().cast<float>();
  }
  glBindBuffer(GL_UNIFORM_BUFFER, g.ubo);
  glBufferSubData(GL_UNIFORM_BUFFER, 0, sizeof(joints), joints.data());
  const Vector3f eye = g.camera.eye.cast<float>();
  const Matrix4f viewProj =
      perspective(static_cast<float>(g.camera.fovDegrees * M_PI / 180.0), float(m_cfg.width) / float(m_cfg.height), 0.05f, 50.0f) *
      lookAt(eye, g.camera.target.cast<float>(), Vector3f::UnitY());
  const Matrix4f violinM = inst.violin.matrix().cast<float>(), bowM = inst.bow.matrix().cast<float>();
  auto drawAll = [&](const Program& p) {
    auto drawList = [&](const std::vector<Mesh>& list, const Matrix4f& model, int skinned) {
      glUniformMatrix4fv(p.model, 1, GL_FALSE, model.data());
      glUniform1i(p.skinned, skinned);
      for (const auto& m : list) {
        if (p.color >= 0) glUniform4f(p.color, m.color[0], m.color[1], m.color[2], m.color[3]);
        if (p.material >= 0) glUniform1i(p.material, m.material);
        glBindVertexArray(m.vao);
        glDrawElements(GL_TRIANGLES, m.count, GL_UNSIGNED_INT, nullptr);
      }
    };
    drawList(g.props, Matrix4f::Identity(), 0);
    drawList(g.body, Matrix4f::Identity(), 1);
    drawList(g.violin, violinM, 0);
    drawList(g.bow, bowM, 0);
  };
  glEnable(GL_DEPTH_TEST);
  // The shadow pass: everything that casts, seen from the key light, depth only.
  if (g.shadowFbo) {
    glBindFramebuffer(GL_FRAMEBUFFER, g.shadowFbo);
    glViewport(0, 0, m_settings.shadowMapSize, m_settings.shadowMapSize);
    glClear(GL_DEPTH_BUFFER_BIT);
    glEnable(GL_POLYGON_OFFSET_FILL);
    glPolygonOffset(1.5f, 3.0f);
    glUseProgram(g.depthOnly.id);
    glUniformMatrix4fv(g.depthOnly.viewProj, 1, GL_FALSE, g.lightViewProj.data());
    drawAll(g.depthOnly);
    glDisable(GL_POLYGON_OFFSET_FILL);
  }
  // The camera's pass, multisampled when MSAA is on, then resolved.
  glBindFramebuffer(GL_FRAMEBUFFER, g.msFbo ? g.msFbo : g.fbo);
  glViewport(0, 0, m_iw, m_ih);
  glClearColor(m_cfg.background[0], m_cfg.background[1], m_cfg.background[2], 1);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  const Program& p = g.shade;
  glUseProgram(p.id);
  glUniformMatrix4fv(p.viewProj, 1, GL_FALSE, viewProj.data());
  glUniformMatrix4fv(p.lightViewProj, 1, GL_FALSE, g.lightViewProj.data());
  glUniform3f(p.eye, eye.x(), eye.y(), eye.z());
  const Vector3f keyDir = (kKeyTarget - kKeyPos).normalized();
  glUniform3f(p.keyPos, kKeyPos.x(), kKeyPos.y(), kKeyPos.z());
  glUniform3f(p.keyDir, keyDir.x(), keyDir.y(), keyDir.z());
  glUniform1f(p.shadowTexel, m_settings.shadowMapSize > 0 ? 1.0f / float(m_settings.shadowMapSize) : 0.0f);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, g.shadowTex);
  glUniform1i(p.shadowMap, 0);
  drawAll(p);
  glBindVertexArray(0);
  if (g.msFbo) {
    glBindFramebuffer(GL_READ_FRAMEBUFFER, g.msFbo);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, g.fbo);
    glBlitFramebuffer(0, 0, m_iw, m_ih, 0, 0, m_iw, m_ih, GL_COLOR_BUFFER_BIT, GL_NEAREST);
  }
  if (m_cfg.window) {
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    int w = 0, h = 0;
    glfwGetFramebufferSize(g.window, &w, &h);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, g.fbo);
    glBlitFramebuffer(0, 0, m_iw, m_ih, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_LINEAR);
    glfwSwapBuffers(g.window);
  }
}

void Renderer::readPixels(std::vector<std::uint8_t>& rgb) {
  auto& g = *m_gl;
  glfwMakeContextCurrent(g.window);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, g.fbo);
  if (g.outFbo) {  // scaled up to the requested size first
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, g.outFbo);
    glBlitFramebuffer(0, 0, m_iw, m_ih, 0, 0, m_cfg.width, m_cfg.height, GL_COLOR_BUFFER_BIT, GL_LINEAR);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, g.outFbo);
  }
  rgb.resize(static_cast<std::size_t>(m_cfg.width) * m_cfg.height * 3);
  auto& flipped = g.readBack;
  flipped.resize(rgb.size());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, m_cfg.width, m_cfg.height, GL_RGB, GL_UNSIGNED_BYTE, flipped.data());
  const std::size_t row = static_cast<std::size_t>(m_cfg.width) * 3;
  for (int y = 0; y < m_cfg.height; ++y)
    std::copy_n(&flipped[static_cast<std::size_t>(m_cfg.height - 1 - y) * row], row, &rgb[static_cast<std::size_t>(y) * row]);
}

bool Renderer::windowClosed() const { return m_gl->window && glfwWindowShouldClose(m_gl->window); }
void Renderer::pollEvents() { glfwPollEvents(); }

}  // namespace animator::render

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
uniform int uSkinned;
out vec3 vNormal;
out vec3 vWorld;
void main() {
  mat4 skin = mat4(1.0);
  if (uSkinned == 1)
    skin = aWeights.x * uJoint[aJoints.x] + aWeights.y * uJoint[aJoints.y] +
           aWeights.z * uJoint[aJoints.z] + aWeights.w * uJoint[aJoints.w];
  vec4 w = uModel * skin * vec4(aPos, 1.0);
  vWorld = w.xyz;
  vNormal = mat3(uModel * skin) * aNormal;
  gl_Position = uViewProj * w;
}
)";
const char* kFragment = R"(#version 330 core
in vec3 vNormal;
in vec3 vWorld;
uniform vec4 uColor;
uniform vec3 uEye;
uniform int uFloor;
out vec4 frag;
void main() {
  vec3 n = normalize(vNormal);
  if (!gl_FrontFacing) n = -n;
  vec3 base = uColor.rgb;
  if (uFloor == 1) {
    float c = mod(floor(vWorld.x * 2.0) + floor(vWorld.z * 2.0), 2.0);
    base = mix(vec3(0.20, 0.17, 0.14), vec3(0.26, 0.22, 0.18), c);
    base *= clamp(1.4 - length(vWorld.xz) * 0.25, 0.2, 1.0);  // a pool of light around the player
  }
  vec3 key = normalize(vec3(0.5, 1.0, 0.9)), fill = normalize(vec3(-0.7, 0.4, 0.4));
  float d = max(dot(n, key), 0.0) * 0.8 + max(dot(n, fill), 0.0) * 0.3;
  vec3 v = normalize(uEye - vWorld);
  float s = pow(max(dot(n, normalize(key + v)), 0.0), 32.0) * 0.2;
  vec3 c = base * (0.18 + d) + vec3(s);
  frag = vec4(pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}
)";

struct GpuVertex {
  float p[3], n[3];
  std::uint16_t j[4];
  float w[4];
};
struct Mesh {
  GLuint vao = 0, vbo = 0, ebo = 0;
  GLsizei count = 0;
  std::array<float, 4> color{};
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
}  // namespace

struct Renderer::Gl {
  GLFWwindow* window = nullptr;
  GLuint program = 0, ubo = 0, fbo = 0, color = 0, depth = 0;
  GLint uViewProj = -1, uModel = -1, uSkinned = -1, uColor = -1, uEye = -1, uFloor = -1;
  std::vector<Mesh> body, violin, bow;
  Mesh floor;
  std::vector<std::uint8_t> readBack;  // GL's bottom-up rows, reused frame after frame
};

Renderer::Renderer(const RendererConfig& cfg, const avatar::Avatar& avatar)
    : m_cfg(cfg), m_avatar(avatar), m_gl(std::make_unique<Gl>()) {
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
  const GLuint vs = compile(GL_VERTEX_SHADER, kVertex), fs = compile(GL_FRAGMENT_SHADER, kFragment);
  auto& g = *m_gl;
  g.program = glCreateProgram();
  glAttachShader(g.program, vs);
  glAttachShader(g.program, fs);
  glLinkProgram(g.program);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(g.program, GL_LINK_STATUS, &ok);
  if (!ok) throw duet::Error("renderer: shader program does not link");
  g.uViewProj = glGetUniformLocation(g.program, "uViewProj");
  g.uModel = glGetUniformLocation(g.program, "uModel");
  g.uSkinned = glGetUniformLocation(g.program, "uSkinned");
  g.uColor = glGetUniformLocation(g.program, "uColor");
  g.uEye = glGetUniformLocation(g.program, "uEye");
  g.uFloor = glGetUniformLocation(g.program, "uFloor");
  glUniformBlockBinding(g.program, glGetUniformBlockIndex(g.program, "Joints"), 0);
  glGenBuffers(1, &g.ubo);
  glBindBuffer(GL_UNIFORM_BUFFER, g.ubo);
  glBufferData(GL_UNIFORM_BUFFER, kMaxJoints * 64, nullptr, GL_DYNAMIC_DRAW);
  glBindBufferBase(GL_UNIFORM_BUFFER, 0, g.ubo);
  // The off-screen target, exactly the requested size.
  glGenFramebuffers(1, &g.fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, g.fbo);
  glGenRenderbuffers(1, &g.color);
  glBindRenderbuffer(GL_RENDERBUFFER, g.color);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, cfg.width, cfg.height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, g.color);
  glGenRenderbuffers(1, &g.depth);
  glBindRenderbuffer(GL_RENDERBUFFER, g.depth);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, cfg.width, cfg.height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, g.depth);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw duet::Error("renderer: the off-screen framebuffer is incomplete");
  for (const auto& p : avatar.body) g.body.push_back(upload(p));
  for (const auto& p : avatar.violin) g.violin.push_back(upload(p));
  for (const auto& p : avatar.bow) g.bow.push_back(upload(p));
  avatar::Primitive floor{"floor", {1, 1, 1, 1}, {}, {}};
  for (int i = 0; i < 4; ++i) {
    avatar::Vertex v;
    v.position = Vector3f(i % 2 ? 6.0f : -6.0f, 0.0f, i / 2 ? 6.0f : -6.0f);
    v.normal = Vector3f::UnitY();
    v.weights = {1, 0, 0, 0};
    floor.vertices.push_back(v);
  }
  floor.indices = {0, 2, 1, 1, 2, 3};
  g.floor = upload(floor);
}

Renderer::~Renderer() {
  if (!m_gl || !m_gl->window) return;
  glfwMakeContextCurrent(m_gl->window);
  for (auto* list : {&m_gl->body, &m_gl->violin, &m_gl->bow})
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
  const Vector3f eye = m_cfg.eye.cast<float>();
  const Matrix4f viewProj =
      perspective(static_cast<float>(m_cfg.fovDegrees * M_PI / 180.0), float(m_cfg.width) / float(m_cfg.height), 0.05f, 50.0f) *
      lookAt(eye, m_cfg.target.cast<float>(), Vector3f::UnitY());
  auto pass = [&](int w, int h) {
    glViewport(0, 0, w, h);
    glClearColor(m_cfg.background[0], m_cfg.background[1], m_cfg.background[2], 1);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glUseProgram(g.program);
    glUniformMatrix4fv(g.uViewProj, 1, GL_FALSE, viewProj.data());
    glUniform3f(g.uEye, eye.x(), eye.y(), eye.z());
    auto drawList = [&](const std::vector<Mesh>& list, const Matrix4f& model, int skinned, int isFloor) {
      glUniformMatrix4fv(g.uModel, 1, GL_FALSE, model.data());
      glUniform1i(g.uSkinned, skinned);
      glUniform1i(g.uFloor, isFloor);
      for (const auto& m : list) {
        glUniform4f(g.uColor, m.color[0], m.color[1], m.color[2], m.color[3]);
        glBindVertexArray(m.vao);
        glDrawElements(GL_TRIANGLES, m.count, GL_UNSIGNED_INT, nullptr);
      }
    };
    drawList({g.floor}, Matrix4f::Identity(), 0, 1);
    drawList(g.body, Matrix4f::Identity(), 1, 0);
    drawList(g.violin, inst.violin.matrix().cast<float>(), 0, 0);
    drawList(g.bow, inst.bow.matrix().cast<float>(), 0, 0);
    glBindVertexArray(0);
  };
  glBindFramebuffer(GL_FRAMEBUFFER, g.fbo);
  pass(m_cfg.width, m_cfg.height);
  if (m_cfg.window) {
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    int w = 0, h = 0;
    glfwGetFramebufferSize(g.window, &w, &h);
    glBindFramebuffer(GL_READ_FRAMEBUFFER, g.fbo);
    glBlitFramebuffer(0, 0, m_cfg.width, m_cfg.height, 0, 0, w, h, GL_COLOR_BUFFER_BIT, GL_LINEAR);
    glfwSwapBuffers(g.window);
  }
}

void Renderer::readPixels(std::vector<std::uint8_t>& rgb) {
  auto& g = *m_gl;
  glfwMakeContextCurrent(g.window);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, g.fbo);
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

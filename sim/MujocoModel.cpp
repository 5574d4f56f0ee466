#include "sim/MujocoModel.hpp"

#include <mujoco/mujoco.h>

#include <cstring>
#include <memory>
#include <mutex>
#include <stdexcept>

namespace scanbench {

namespace {

// MuJoCo reports errors through a global hook that must not return; we unwind by exception
// (the hook is called from our own calls into the library).
void onMujocoError(const char* msg) { throw std::runtime_error(std::string("MuJoCo: ") + (msg ? msg : "unknown error")); }
void onMujocoWarning(const char*) {}

void installHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = onMujocoError;
    mju_user_warning = onMujocoWarning;
  });
}

}  // namespace

void checkMujocoState(const mjModel_*, const mjData_* d) {
  for (int w : {mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC})
    if (d->warning[w].number > 0)
      throw std::runtime_error("MuJoCo: the simulation diverged (" +
                               std::string(w == mjWARN_BADQPOS ? "position" : w == mjWARN_BADQVEL ? "velocity" : "acceleration") +
                               " of dof " + std::to_string(d->warning[w].lastinfo) + "); check the vehicle's parameters");
}

MujocoModel::MujocoModel(const std::string& xml, const std::string& name) {
  installHandlers();
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  if (mj_makeEmptyFileVFS(vfs.get(), name.c_str(), static_cast<int>(xml.size())) != 0)
    throw std::runtime_error("MuJoCo: cannot create in-memory model file");
  const int idx = mj_findFileVFS(vfs.get(), name.c_str());
  std::memcpy(vfs->filedata[idx], xml.data(), xml.size());
  char err[1000] = "";
  model_ = mj_loadXML(name.c_str(), vfs.get(), err, sizeof err);
  mj_deleteVFS(vfs.get());
  if (!model_) throw std::runtime_error(std::string("MuJoCo: ") + err);
  data_ = mj_makeData(model_);
}

MujocoModel::~MujocoModel() {
  if (data_) mj_deleteData(data_);
  if (model_) mj_deleteModel(model_);
}

int MujocoModel::id(int type, const char* name) const {
  const int i = mj_name2id(model_, type, name);
  if (i < 0) throw std::runtime_error(std::string("MuJoCo: the model has no '") + name + "'");
  return i;
}

}  // namespace scanbench

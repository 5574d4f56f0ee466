#pragma once
/// A MuJoCo 2.2 model and its data loaded from MJCF text held in memory, with MuJoCo's errors
/// turned into exceptions carrying its own message (NOTES: its default handler exits).
#include <string>

struct mjModel_;
struct mjData_;

namespace scanbench {

/// Throws std::runtime_error when MuJoCo found the state diverged (bad position, velocity or
/// acceleration: it then resets the simulation to its start, which would rewind time).
void checkMujocoState(const mjModel_* model, const mjData_* data);

class MujocoModel {
 public:
  /// Throws std::runtime_error("MuJoCo: <its message>") when the model does not load.
  MujocoModel(const std::string& xml, const std::string& name);
  ~MujocoModel();
  MujocoModel(const MujocoModel&) = delete;
  MujocoModel& operator=(const MujocoModel&) = delete;
  mjModel_* model() const { return model_; }
  mjData_* data() const { return data_; }
  /// Index of a named object; throws std::runtime_error naming it when absent.
  int id(int type, const char* name) const;

 private:
  mjModel_* model_ = nullptr;
  mjData_* data_ = nullptr;
};

}  // namespace scanbench

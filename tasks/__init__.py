"""Named scenarios (a registry of data), scenario files, and the command-line tools."""

import warnings

# dm_control picks its OpenGL backend when imported and, with MUJOCO_GL unset, tries glfw first; without a display
# glfw then warns (GLFWError), although the geometric camera never renders. Its failures matter only to the rendered
# camera, which records them itself and reports a missing backend in its one error line (uav_mj/sensing/cubemap.py).
warnings.filterwarnings("ignore", module="glfw")

// The escaping JSON writer of reports and manifests lives in the public header, which the program's
// sweep table uses too.
#pragma once

#include "spillway/json_text.hpp"

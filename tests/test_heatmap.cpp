// Heat maps of an error: the colour bar's range, its colours, and the coloured PLY.
#include <gtest/gtest.h>

#include "basrelief/heatmap.h"

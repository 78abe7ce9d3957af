-- The Lua side of the differential oracle (tests/oracle/, docs/reliability.md).
--
-- Every generated Lua program runs after these helpers, which give Lua 5.4 the ups
-- semantics that the two languages do not share (docs/language.md):
--
--   FMT(x)      lang::format_number: "%.6f", trailing zeros and then a trailing "." dropped,
--               "-0" printed "0"; nan, inf, -inf spelled so.
--   P(...)      print: each value formatted (numbers by FMT, booleans true/false, strings
--               as they are), separated by one space, then a newline.
--   N(x)        the result of + - * : a non-finite number is an error in ups.
--   D(a, b)     a / b: division by zero is an error, so is a non-finite quotient.
--   SQ(x)       sqrt(x): x < 0 is an error (Lua would give nan).
--   SIN, COS, TAN  of degrees, converted exactly as kin::deg2rad does (d * pi / 180);
--   ASIN, ACOS, ATAN2  to degrees as kin::rad2deg does (r * 180 / pi); ASIN and ACOS of a
--               value beyond [-1, 1] are an error.
--   U(x)        a read of a variable that may not have a value yet: an error in ups
--               ("used before it has a value"), nil in Lua.
--   V(x)        the value of a call whose procedure may end without `return VALUE`.
--   FIN(v,l,s)  the test of ups's `for` (ups FOR_IN): s > 0 ? v <= l : v >= l.
--   RUN(f)      runs a program; an error ends it with the line "\1error KIND". A program
--               stops with "instruction budget" after 5e7 Lua instructions and with
--               "output limit" beyond 256 KiB printed: generated programs need far less.
--
-- Errors are tables {ups_error = KIND}; the driver compares KIND with the class of the ups
-- runtime error (oracle.cpp, classify_ups_error). Any other Lua error is reported as
-- "lua: MESSAGE" and is always a difference: it means the generator emitted something the
-- two languages do not agree on.

function FMT(x)
  if x ~= x then return "nan" end
  if x == math.huge then return "inf" end
  if x == -math.huge then return "-inf" end
  local s = string.format("%.6f", x)
  s = s:gsub("0+$", ""):gsub("%.$", "")
  if s == "-0" then s = "0" end
  return s
end

local OUTPUT_LIMIT, written = 262144, 0   -- bytes per program, as the ups runner

function P(...)
  local n = select("#", ...)
  local t = {}
  for i = 1, n do
    local v = select(i, ...)
    local ty = type(v)
    if ty == "number" then t[i] = FMT(v)
    elseif ty == "boolean" then t[i] = v and "true" or "false"
    elseif ty == "string" then t[i] = v
    else t[i] = "<" .. ty .. ">" end
  end
  local line = table.concat(t, " ") .. "\n"
  written = written + #line
  if written > OUTPUT_LIMIT then error({ups_error = "output limit"}, 0) end
  io.write(line)
end

local function ERR(kind) error({ups_error = kind}, 0) end

function N(x)
  if x ~= x or x == math.huge or x == -math.huge then ERR("non-finite number") end
  return x
end
function D(a, b)
  if b == 0 then ERR("division by zero") end
  return N(a / b)
end
function SQ(x)
  if x < 0 then ERR("sqrt of a negative number") end
  return math.sqrt(x)
end
function SIN(x) return math.sin(x * math.pi / 180.0) end
function COS(x) return math.cos(x * math.pi / 180.0) end
function TAN(x) return math.tan(x * math.pi / 180.0) end
function ASIN(x)
  if x < -1 or x > 1 then ERR("asin or acos beyond [-1, 1]") end
  return math.asin(x) * 180.0 / math.pi
end
function ACOS(x)
  if x < -1 or x > 1 then ERR("asin or acos beyond [-1, 1]") end
  return math.acos(x) * 180.0 / math.pi
end
function ATAN2(y, x) return math.atan(y, x) * 180.0 / math.pi end
function U(x)
  if x == nil then ERR("used before it has a value") end
  return x
end
function V(x)
  if x == nil then ERR("returned no value") end
  return x
end
function FIN(v, l, s)
  if s > 0 then return v <= l end
  return v >= l
end

local BUDGET = 50000000   -- VM instructions per program; generated programs use far fewer
function RUN(f)
  written = 0
  debug.sethook(function() ERR("instruction budget") end, "", BUDGET)
  local ok, e = pcall(f)
  debug.sethook()
  if not ok then
    local kind
    if type(e) == "table" and e.ups_error then kind = e.ups_error else kind = "lua: " .. tostring(e) end
    io.write("\1error ", kind, "\n")
  end
end

-- Batch mode (the oracle's runner): FILE holds programs, each as "#LENGTH\n" and LENGTH
-- bytes; each runs in a fresh global table, followed by the line "\1end".
function BATCH(path)
  local fh = assert(io.open(path, "rb"))
  local data = fh:read("a")
  fh:close()
  local pos = 1
  while pos <= #data do
    local len, after = data:match("^#(%d+)\n()", pos)
    if not len then error("oracle batch: bad header at byte " .. pos) end
    local src = data:sub(after, after + tonumber(len) - 1)
    pos = after + tonumber(len)
    local env = setmetatable({}, {__index = _G})
    local chunk, msg = load(src, "=case", "t", env)
    if chunk then chunk() else io.write("\1error lua syntax: ", msg, "\n") end
    io.write("\1end\n")
  end
end

-- The Lua side of the differential oracle (tests/oracle/, docs/reliability.md).
--
-- Every generated Lua program runs after these helpers, which give Lua 5.4 the ups
-- semantics that the two languages do not share (docs/language.md):
--
--   FMT(x)      lang::format_shortest: the fewest digits that read back to x (%.Pe for the
--               smallest P), laid out fixed for 1e-6 <= |x| < 1e21 and with an exponent
--               outside (1e-7, 1.5e+21), "-0" printed "0"; nan, inf, -inf spelled so.
--   STR(v)      str(v): FMT for numbers, [a, b] for lists, true/false, strings as they are.
--   MOD, IDIV, POW  % (floored, as Lua's), // and ^, with ups's errors (0 divisor, non-finite).
--   FLOOR, CEIL, ROUND, INT, SIGN, CLAMP, EXP, LOG  the built-ins (no -0; log of x <= 0 and
--               clamp with lo > hi are errors).
--   LEN, IX, SETIX, CP  len(L), L[i] and L[i] = v with ups's range check, a copy of a list.
--   P(...)      print: each value as STR writes it, separated by one space, then a newline.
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
  if math.type(x) == "integer" then x = x + 0.0 end
  if x ~= x then return "nan" end
  if x == math.huge then return "inf" end
  if x == -math.huge then return "-inf" end
  if x == 0 then return "0" end
  -- The fewest significant digits that read back to x, as std::to_chars finds them: for
  -- P = 1, 2, ... the correctly rounded P digits (%.Pe), or, where x is a power of two and
  -- the gap below it is half the gap above, the P digits one unit away on the other side.
  local sign, digits, e
  for p = 0, 16 do
    local s = string.format("%." .. p .. "e", x)
    local sg, first, rest, ex = s:match("^(-?)(%d)%.?(%d*)e([-+]%d+)$")
    local M = math.tointeger(tonumber(first .. rest))
    local E = tonumber(ex) - p   -- |x| is about M * 10^E
    for _, m in ipairs({M, M - 1, M + 1}) do
      if m > 0 and tonumber(sg .. m .. "e" .. E) == x then
        sign, digits = sg, tostring(m)
        e = E + #digits - 1
        break
      end
    end
    if digits then break end
  end
  digits = digits:gsub("0+$", "")
  if digits == "" then digits = "0" end
  local k, n = #digits, e + 1   -- x = 0.DIGITS * 10^n
  local out
  if n > -6 and n <= 21 then
    if k <= n then out = digits .. string.rep("0", n - k)
    elseif n > 0 then out = digits:sub(1, n) .. "." .. digits:sub(n + 1)
    else out = "0." .. string.rep("0", -n) .. digits end
  else
    out = digits:sub(1, 1)
    if k > 1 then out = out .. "." .. digits:sub(2) end
    out = out .. (e < 0 and "e-" or "e+") .. tostring(math.abs(e))
  end
  return sign .. out
end

-- str(x) and print: numbers by FMT, lists (tables of numbers) as [a, b], booleans, strings.
function STR(v)
  local ty = type(v)
  if ty == "number" then return FMT(v)
  elseif ty == "boolean" then return v and "true" or "false"
  elseif ty == "string" then return v
  elseif ty == "table" then
    local t = {}
    for i = 1, #v do t[i] = STR(v[i]) end
    return "[" .. table.concat(t, ", ") .. "]"
  end
  return "<" .. ty .. ">"
end

local OUTPUT_LIMIT, written = 262144, 0   -- bytes per program, as the ups runner

function P(...)
  local n = select("#", ...)
  local t = {}
  for i = 1, n do
    local v = select(i, ...)
    t[i] = STR(v)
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
function MOD(a, b)
  if b == 0 then ERR("division by zero") end
  return N(a % b)
end
function IDIV(a, b)
  if b == 0 then ERR("division by zero") end
  return N(a // b)
end
function POW(a, b) return N(a ^ b) end
-- floor, ceil, round, int give +0, never -0 (ups); math.floor gives an integer when it can.
function FLOOR(x) return math.floor(x) + 0.0 end
function CEIL(x) return math.ceil(x) + 0.0 end
function INT(x)
  if x >= 0 then return math.floor(x) + 0.0 end
  return -math.floor(-x) + 0.0
end
function ROUND(x)   -- half away from zero, exactly (C's round)
  local a = math.abs(x)
  local f = math.floor(a) + 0.0
  if a - f >= 0.5 then f = f + 1.0 end
  if x < 0 then f = -f end
  return f + 0.0
end
function SIGN(x)
  if x > 0 then return 1.0 elseif x < 0 then return -1.0 end
  return 0.0
end
function CLAMP(x, lo, hi)
  if lo > hi then ERR("clamp bounds") end
  if x < lo then return lo elseif x > hi then return hi end
  return x
end
function EXP(x) return N(math.exp(x)) end
function LOG(x)
  if not (x > 0) then ERR("log of a number not above 0") end
  return math.log(x)
end
-- Lists: ups lists are values; the generated programs alias no table, and copy one (CP)
-- where ups would hold its own reference (a for loop's list).
function LEN(l) return #l + 0.0 end
function IX(l, i)
  if i ~= math.floor(i) or i < 1 or i > #l then ERR("index out of range") end
  return l[math.floor(i)]
end
function SETIX(l, i, v)
  if i ~= math.floor(i) or i < 1 or i > #l then ERR("index out of range") end
  l[math.floor(i)] = v
end
function CP(l)
  local t = {}
  for i = 1, #l do t[i] = l[i] end
  return t
end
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

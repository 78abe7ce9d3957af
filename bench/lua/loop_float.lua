-- The 10^7-step loop in floating point (ups numbers are doubles; Lua 5.4 would otherwise
-- use integers for i and s).
local function loop(n)
  local s = 0.0
  for i = 1.0, n do
    s = s + i * 2.0 - 1.0
  end
  return s
end
print(loop(10000000))

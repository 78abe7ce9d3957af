-- A 10^7-step arithmetic loop: the same program as bench_lang's BM_Loop1e7.
local function loop(n)
  local s = 0
  for i = 1, n do
    s = s + i * 2 - 1
  end
  return s
end
print(loop(10000000))

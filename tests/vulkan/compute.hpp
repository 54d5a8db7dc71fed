// A minimal Vulkan compute runner for tests/test_vulkan.cpp and tests/test_vulkan_atlas.cpp, on
// the plain Vulkan C API (libvulkan, no layers, no extensions): one instance and device (Mesa's
// lavapipe, the CPU driver, when installed), host-visible buffers, sampled 3D images filled by
// buffer-to-image copies, and one compute pipeline of storage buffers, uniform buffers and
// combined image samplers (bindings 0, 1, ... of set 0; by default three storage buffers) with 32
// bytes of push constants, run as a sequence of dispatches in one submit. Every failure throws
// tprobe_vk::Error naming the call and its VkResult.
#pragma once

#include <vulkan/vulkan.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tprobe_vk {

struct Error : std::runtime_error {
    using std::runtime_error::runtime_error;
};

inline void check(VkResult r, const char* what) {
    if (r != VK_SUCCESS) throw Error(std::string(what) + " failed (VkResult " + std::to_string(int(r)) + ")");
}

// Mesa's lavapipe ICD manifest (/usr/share/vulkan/icd.d/lvp_icd.<arch>.json), or "" if none.
inline std::string lavapipe_icd() {
    std::error_code ec;
    for (const char* dir : {"/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d"}) {
        for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
            const std::string name = e.path().filename().string();
            if (name.rfind("lvp_icd", 0) == 0 && e.path().extension() == ".json") return e.path().string();
        }
    }
    return "";
}

// A Vulkan info struct, zeroed, of type s.
template <typename T> T init(VkStructureType s) {
    T t{};
    t.sType = s;
    return t;
}

struct Buffer {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    void* mapped = nullptr;
    VkDeviceSize size = 0;
};

// A sampled 3D image of one mip level (optimal tiling), its view, and the memory behind it.
struct Image {
    VkImage image = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    VkImageView view = VK_NULL_HANDLE;
    VkFormat format = VK_FORMAT_UNDEFINED;
    VkExtent3D extent{0, 0, 0};
};

struct Dispatch {
    std::uint32_t push[16]; // the 64 bytes of push constants
    std::uint32_t groups;   // workgroups along x
};

class Device {
  public:
    // Unless VK_ICD_FILENAMES or VK_DRIVER_FILES already names a driver, only lavapipe's manifest
    // is offered to the loader (deterministic results whatever else is installed). Prefers a CPU
    // device. Throws Error when there is no Vulkan driver or device.
    Device() {
        if (!std::getenv("VK_ICD_FILENAMES") && !std::getenv("VK_DRIVER_FILES")) {
            const std::string lvp = lavapipe_icd();
            if (!lvp.empty()) {
                setenv("VK_DRIVER_FILES", lvp.c_str(), 0);  // loader 1.3.207 and later
                setenv("VK_ICD_FILENAMES", lvp.c_str(), 0); // older loaders
            }
        }
        auto app = init<VkApplicationInfo>(VK_STRUCTURE_TYPE_APPLICATION_INFO);
        app.pApplicationName = "tprobe_tests";
        app.apiVersion = VK_API_VERSION_1_1;
        auto ici = init<VkInstanceCreateInfo>(VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO);
        ici.pApplicationInfo = &app;
        check(vkCreateInstance(&ici, nullptr, &instance_), "vkCreateInstance");
        try {
            open_device();
        } catch (...) {
            release();
            throw;
        }
    }
    ~Device() { release(); }
    Device(const Device&) = delete;
    Device& operator=(const Device&) = delete;

    const std::string& name() const { return name_; }
    std::string driver() const { return driver_; }
    VkDevice handle() const { return device_; }
    VkQueue queue() const { return queue_; }
    std::uint32_t queue_family() const { return family_; }
    const VkPhysicalDeviceLimits& limits() const { return props_.limits; }

    // A host-visible, coherent, persistently mapped buffer of `size` bytes (zeroed), a storage
    // buffer unless `usage` says otherwise.
    Buffer create_buffer(VkDeviceSize size, VkBufferUsageFlags usage = VK_BUFFER_USAGE_STORAGE_BUFFER_BIT) {
        Buffer b;
        b.size = size;
        auto bci = init<VkBufferCreateInfo>(VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO);
        bci.size = size;
        bci.usage = usage;
        bci.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
        check(vkCreateBuffer(device_, &bci, nullptr, &b.buffer), "vkCreateBuffer");
        VkMemoryRequirements req;
        vkGetBufferMemoryRequirements(device_, b.buffer, &req);
        VkPhysicalDeviceMemoryProperties mp;
        vkGetPhysicalDeviceMemoryProperties(physical_, &mp);
        const VkMemoryPropertyFlags want = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
        std::uint32_t type = UINT32_MAX;
        for (std::uint32_t t = 0; t < mp.memoryTypeCount && type == UINT32_MAX; ++t)
            if ((req.memoryTypeBits & (1u << t)) && (mp.memoryTypes[t].propertyFlags & want) == want) type = t;
        if (type == UINT32_MAX) {
            destroy(b);
            throw Error("no host-visible coherent memory type for a storage buffer");
        }
        auto mai = init<VkMemoryAllocateInfo>(VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO);
        mai.allocationSize = req.size;
        mai.memoryTypeIndex = type;
        try {
            check(vkAllocateMemory(device_, &mai, nullptr, &b.memory), "vkAllocateMemory");
            check(vkBindBufferMemory(device_, b.buffer, b.memory, 0), "vkBindBufferMemory");
            check(vkMapMemory(device_, b.memory, 0, VK_WHOLE_SIZE, 0, &b.mapped), "vkMapMemory");
        } catch (...) {
            destroy(b);
            throw;
        }
        std::memset(b.mapped, 0, std::size_t(size));
        return b;
    }
    void destroy(Buffer& b) {
        if (b.mapped) vkUnmapMemory(device_, b.memory);
        if (b.buffer) vkDestroyBuffer(device_, b.buffer, nullptr);
        if (b.memory) vkFreeMemory(device_, b.memory, nullptr);
        b = Buffer{};
    }

    // Whether `format` can be sampled (and, if `linear`, filtered linearly) in optimal tiling.
    bool can_sample(VkFormat format, bool linear) const {
        VkFormatProperties fp;
        vkGetPhysicalDeviceFormatProperties(physical_, format, &fp);
        VkFormatFeatureFlags want = VK_FORMAT_FEATURE_SAMPLED_IMAGE_BIT | VK_FORMAT_FEATURE_TRANSFER_DST_BIT;
        if (linear) want |= VK_FORMAT_FEATURE_SAMPLED_IMAGE_FILTER_LINEAR_BIT;
        return (fp.optimalTilingFeatures & want) == want;
    }

    // A 3D image of `extent` texels, filled from `data` by `regions` (VkBufferImageCopy, offsets
    // into `data`) and left in SHADER_READ_ONLY_OPTIMAL; texels no region covers are undefined.
    Image create_image(VkFormat format, VkExtent3D extent, const void* data, std::size_t bytes,
                       const std::vector<VkBufferImageCopy>& regions) {
        Image im;
        im.format = format;
        im.extent = extent;
        auto ici = init<VkImageCreateInfo>(VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO);
        ici.imageType = VK_IMAGE_TYPE_3D;
        ici.format = format;
        ici.extent = extent;
        ici.mipLevels = 1;
        ici.arrayLayers = 1;
        ici.samples = VK_SAMPLE_COUNT_1_BIT;
        ici.tiling = VK_IMAGE_TILING_OPTIMAL;
        ici.usage = VK_IMAGE_USAGE_SAMPLED_BIT | VK_IMAGE_USAGE_TRANSFER_DST_BIT;
        ici.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
        ici.initialLayout = VK_IMAGE_LAYOUT_UNDEFINED;
        check(vkCreateImage(device_, &ici, nullptr, &im.image), "vkCreateImage");
        Buffer staging;
        try {
            VkMemoryRequirements req;
            vkGetImageMemoryRequirements(device_, im.image, &req);
            auto mai = init<VkMemoryAllocateInfo>(VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO);
            mai.allocationSize = req.size;
            mai.memoryTypeIndex = memory_type(req.memoryTypeBits, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT);
            check(vkAllocateMemory(device_, &mai, nullptr, &im.memory), "vkAllocateMemory");
            check(vkBindImageMemory(device_, im.image, im.memory, 0), "vkBindImageMemory");
            auto ivci = init<VkImageViewCreateInfo>(VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO);
            ivci.image = im.image;
            ivci.viewType = VK_IMAGE_VIEW_TYPE_3D;
            ivci.format = format;
            ivci.subresourceRange = VkImageSubresourceRange{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
            check(vkCreateImageView(device_, &ivci, nullptr, &im.view), "vkCreateImageView");
            staging = create_buffer(bytes ? bytes : 4, VK_BUFFER_USAGE_TRANSFER_SRC_BIT);
            if (bytes) std::memcpy(staging.mapped, data, bytes);
            one_time([&](VkCommandBuffer cmd) {
                auto to_dst = init<VkImageMemoryBarrier>(VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER);
                to_dst.srcAccessMask = 0;
                to_dst.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
                to_dst.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;
                to_dst.newLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
                to_dst.srcQueueFamilyIndex = to_dst.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
                to_dst.image = im.image;
                to_dst.subresourceRange = VkImageSubresourceRange{VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
                vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0, nullptr, 1,
                                     &to_dst);
                if (!regions.empty())
                    vkCmdCopyBufferToImage(cmd, staging.buffer, im.image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                                           std::uint32_t(regions.size()), regions.data());
                auto to_read = to_dst;
                to_read.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
                to_read.dstAccessMask = VK_ACCESS_SHADER_READ_BIT;
                to_read.oldLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
                to_read.newLayout = VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL;
                vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, 0, 0, nullptr, 0, nullptr,
                                     1, &to_read);
            });
        } catch (...) {
            destroy(staging);
            destroy(im);
            throw;
        }
        destroy(staging);
        return im;
    }
    void destroy(Image& im) {
        if (im.view) vkDestroyImageView(device_, im.view, nullptr);
        if (im.image) vkDestroyImage(device_, im.image, nullptr);
        if (im.memory) vkFreeMemory(device_, im.memory, nullptr);
        im = Image{};
    }

    // A sampler of one mip level, clamped to the edge: nearest or (trilinear within the level) linear.
    VkSampler create_sampler(bool linear) {
        auto sci = init<VkSamplerCreateInfo>(VK_STRUCTURE_TYPE_SAMPLER_CREATE_INFO);
        sci.magFilter = sci.minFilter = linear ? VK_FILTER_LINEAR : VK_FILTER_NEAREST;
        sci.mipmapMode = VK_SAMPLER_MIPMAP_MODE_NEAREST;
        sci.addressModeU = sci.addressModeV = sci.addressModeW = VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE;
        sci.maxLod = 0.0f;
        VkSampler s = VK_NULL_HANDLE;
        check(vkCreateSampler(device_, &sci, nullptr, &s), "vkCreateSampler");
        return s;
    }
    void destroy(VkSampler& s) {
        if (s) vkDestroySampler(device_, s, nullptr);
        s = VK_NULL_HANDLE;
    }

  private:
    // A memory type among `bits`, with `prefer` if one has it.
    std::uint32_t memory_type(std::uint32_t bits, VkMemoryPropertyFlags prefer) const {
        VkPhysicalDeviceMemoryProperties mp;
        vkGetPhysicalDeviceMemoryProperties(physical_, &mp);
        std::uint32_t any = UINT32_MAX;
        for (std::uint32_t t = 0; t < mp.memoryTypeCount; ++t) {
            if (!(bits & (1u << t))) continue;
            if ((mp.memoryTypes[t].propertyFlags & prefer) == prefer) return t;
            if (any == UINT32_MAX) any = t;
        }
        if (any == UINT32_MAX) throw Error("no memory type for an image");
        return any;
    }
    // Records `record` into a fresh command buffer, submits it and waits.
    template <typename Record> void one_time(Record&& record) {
        VkCommandPool pool = VK_NULL_HANDLE;
        VkFence fence = VK_NULL_HANDLE;
        auto cpi = init<VkCommandPoolCreateInfo>(VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO);
        cpi.queueFamilyIndex = family_;
        check(vkCreateCommandPool(device_, &cpi, nullptr, &pool), "vkCreateCommandPool");
        try {
            VkCommandBuffer cmd;
            auto cbai = init<VkCommandBufferAllocateInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO);
            cbai.commandPool = pool;
            cbai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
            cbai.commandBufferCount = 1;
            check(vkAllocateCommandBuffers(device_, &cbai, &cmd), "vkAllocateCommandBuffers");
            auto begin = init<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
            begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
            check(vkBeginCommandBuffer(cmd, &begin), "vkBeginCommandBuffer");
            record(cmd);
            check(vkEndCommandBuffer(cmd), "vkEndCommandBuffer");
            auto fci = init<VkFenceCreateInfo>(VK_STRUCTURE_TYPE_FENCE_CREATE_INFO);
            check(vkCreateFence(device_, &fci, nullptr, &fence), "vkCreateFence");
            auto si = init<VkSubmitInfo>(VK_STRUCTURE_TYPE_SUBMIT_INFO);
            si.commandBufferCount = 1;
            si.pCommandBuffers = &cmd;
            check(vkQueueSubmit(queue_, 1, &si, fence), "vkQueueSubmit");
            check(vkWaitForFences(device_, 1, &fence, VK_TRUE, UINT64_MAX), "vkWaitForFences");
        } catch (...) {
            if (fence) vkDestroyFence(device_, fence, nullptr);
            vkDestroyCommandPool(device_, pool, nullptr);
            throw;
        }
        vkDestroyFence(device_, fence, nullptr);
        vkDestroyCommandPool(device_, pool, nullptr);
    }
    void open_device() {
        std::uint32_t n = 0;
        check(vkEnumeratePhysicalDevices(instance_, &n, nullptr), "vkEnumeratePhysicalDevices");
        if (n == 0) throw Error("no Vulkan physical device");
        std::vector<VkPhysicalDevice> devs(n);
        check(vkEnumeratePhysicalDevices(instance_, &n, devs.data()), "vkEnumeratePhysicalDevices");
        int best = -1, best_score = -1;
        for (std::uint32_t d = 0; d < n; ++d) {
            VkPhysicalDeviceProperties p;
            vkGetPhysicalDeviceProperties(devs[d], &p);
            const int score = p.deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU ? 2 : 1;
            if (score > best_score && compute_family(devs[d]) != UINT32_MAX) best = int(d), best_score = score;
        }
        if (best < 0) throw Error("no Vulkan device with a compute queue");
        physical_ = devs[std::size_t(best)];
        vkGetPhysicalDeviceProperties(physical_, &props_);
        name_ = props_.deviceName;
        driver_ = std::to_string(VK_VERSION_MAJOR(props_.driverVersion)) + "." + std::to_string(VK_VERSION_MINOR(props_.driverVersion)) +
                  "." + std::to_string(VK_VERSION_PATCH(props_.driverVersion));
        family_ = compute_family(physical_);
        const float priority = 1.0f;
        auto qci = init<VkDeviceQueueCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO);
        qci.queueFamilyIndex = family_;
        qci.queueCount = 1;
        qci.pQueuePriorities = &priority;
        auto dci = init<VkDeviceCreateInfo>(VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO);
        dci.queueCreateInfoCount = 1;
        dci.pQueueCreateInfos = &qci;
        check(vkCreateDevice(physical_, &dci, nullptr, &device_), "vkCreateDevice");
        vkGetDeviceQueue(device_, family_, 0, &queue_);
    }
    static std::uint32_t compute_family(VkPhysicalDevice d) {
        std::uint32_t n = 0;
        vkGetPhysicalDeviceQueueFamilyProperties(d, &n, nullptr);
        std::vector<VkQueueFamilyProperties> q(n);
        vkGetPhysicalDeviceQueueFamilyProperties(d, &n, q.data());
        for (std::uint32_t f = 0; f < n; ++f)
            if (q[f].queueFlags & VK_QUEUE_COMPUTE_BIT) return f;
        return UINT32_MAX;
    }
    void release() {
        if (device_) vkDestroyDevice(device_, nullptr);
        if (instance_) vkDestroyInstance(instance_, nullptr);
        device_ = VK_NULL_HANDLE;
        instance_ = VK_NULL_HANDLE;
    }
    VkInstance instance_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkPhysicalDeviceProperties props_{};
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    std::uint32_t family_ = 0;
    std::string name_, driver_;
};

// What a binding of a Program's set holds: a buffer, or an image with its sampler.
struct Resource {
    const Buffer* buffer = nullptr;
    const Image* image = nullptr;
    VkSampler sampler = VK_NULL_HANDLE;
};

// A compute pipeline of descriptors of `types` (binding k of set 0 has types[k]; by default three
// storage buffers) and 64 bytes of push constants, from SPIR-V words.
class Program {
  public:
    Program(Device& dev, const std::vector<std::uint32_t>& spirv,
            std::vector<VkDescriptorType> types = {VK_DESCRIPTOR_TYPE_STORAGE_BUFFER, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER,
                                                   VK_DESCRIPTOR_TYPE_STORAGE_BUFFER})
        : dev_(dev), types_(std::move(types)) {
        try {
            create(spirv);
        } catch (...) {
            release();
            throw;
        }
    }
    ~Program() { release(); }
    Program(const Program&) = delete;
    Program& operator=(const Program&) = delete;

    // Binds the three buffers, records the dispatches (push constants, then vkCmdDispatch; a
    // barrier between them is not needed: they write disjoint ranges), submits and waits.
    void run(const Buffer& b0, const Buffer& b1, const Buffer& b2, const std::vector<Dispatch>& dispatches) {
        Resource r[3];
        r[0].buffer = &b0, r[1].buffer = &b1, r[2].buffer = &b2;
        run(std::vector<Resource>(r, r + 3), dispatches);
    }
    // As above, binding k to resources[k] (a buffer or an image and sampler, as types[k] says).
    void run(const std::vector<Resource>& resources, const std::vector<Dispatch>& dispatches) {
        VkDevice d = dev_.handle();
        if (resources.size() != types_.size()) throw Error("Program::run: one resource per binding");
        const std::size_t n = types_.size();
        std::vector<VkDescriptorBufferInfo> binfo(n);
        std::vector<VkDescriptorImageInfo> iinfo(n);
        std::vector<VkWriteDescriptorSet> writes(n);
        for (std::size_t k = 0; k < n; ++k) {
            writes[k] = init<VkWriteDescriptorSet>(VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET);
            writes[k].dstSet = set_;
            writes[k].dstBinding = std::uint32_t(k);
            writes[k].descriptorCount = 1;
            writes[k].descriptorType = types_[k];
            if (types_[k] == VK_DESCRIPTOR_TYPE_COMBINED_IMAGE_SAMPLER) {
                if (!resources[k].image || !resources[k].sampler)
                    throw Error("Program::run: binding " + std::to_string(k) + " needs an image");
                iinfo[k] = VkDescriptorImageInfo{resources[k].sampler, resources[k].image->view, VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL};
                writes[k].pImageInfo = &iinfo[k];
            } else {
                if (!resources[k].buffer) throw Error("Program::run: binding " + std::to_string(k) + " needs a buffer");
                binfo[k] = VkDescriptorBufferInfo{resources[k].buffer->buffer, 0, VK_WHOLE_SIZE};
                writes[k].pBufferInfo = &binfo[k];
            }
        }
        vkUpdateDescriptorSets(d, std::uint32_t(n), writes.data(), 0, nullptr);
        check(vkResetCommandPool(d, pool_, 0), "vkResetCommandPool");
        auto begin = init<VkCommandBufferBeginInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO);
        begin.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        check(vkBeginCommandBuffer(cmd_, &begin), "vkBeginCommandBuffer");
        vkCmdBindPipeline(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_);
        vkCmdBindDescriptorSets(cmd_, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &set_, 0, nullptr);
        for (const Dispatch& x : dispatches) {
            vkCmdPushConstants(cmd_, layout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof x.push, x.push);
            vkCmdDispatch(cmd_, x.groups, 1, 1);
        }
        // Make the shader writes visible to the host's reads of the mapped memory.
        auto mb = init<VkMemoryBarrier>(VK_STRUCTURE_TYPE_MEMORY_BARRIER);
        mb.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
        mb.dstAccessMask = VK_ACCESS_HOST_READ_BIT;
        vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_PIPELINE_STAGE_HOST_BIT, 0, 1, &mb, 0, nullptr, 0, nullptr);
        check(vkEndCommandBuffer(cmd_), "vkEndCommandBuffer");
        auto si = init<VkSubmitInfo>(VK_STRUCTURE_TYPE_SUBMIT_INFO);
        si.commandBufferCount = 1;
        si.pCommandBuffers = &cmd_;
        check(vkResetFences(d, 1, &fence_), "vkResetFences");
        check(vkQueueSubmit(dev_.queue(), 1, &si, fence_), "vkQueueSubmit");
        check(vkWaitForFences(d, 1, &fence_, VK_TRUE, UINT64_MAX), "vkWaitForFences");
    }

  private:
    void create(const std::vector<std::uint32_t>& spirv) {
        VkDevice d = dev_.handle();
        auto smci = init<VkShaderModuleCreateInfo>(VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO);
        smci.codeSize = spirv.size() * sizeof(std::uint32_t);
        smci.pCode = spirv.data();
        check(vkCreateShaderModule(d, &smci, nullptr, &module_), "vkCreateShaderModule");
        std::vector<VkDescriptorSetLayoutBinding> bind;
        for (std::uint32_t k = 0; k < std::uint32_t(types_.size()); ++k)
            bind.push_back(VkDescriptorSetLayoutBinding{k, types_[k], 1, VK_SHADER_STAGE_COMPUTE_BIT, nullptr});
        auto dslci = init<VkDescriptorSetLayoutCreateInfo>(VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO);
        dslci.bindingCount = std::uint32_t(bind.size());
        dslci.pBindings = bind.data();
        check(vkCreateDescriptorSetLayout(d, &dslci, nullptr, &set_layout_), "vkCreateDescriptorSetLayout");
        VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(Dispatch::push)};
        auto plci = init<VkPipelineLayoutCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO);
        plci.setLayoutCount = 1;
        plci.pSetLayouts = &set_layout_;
        plci.pushConstantRangeCount = 1;
        plci.pPushConstantRanges = &range;
        check(vkCreatePipelineLayout(d, &plci, nullptr, &layout_), "vkCreatePipelineLayout");
        auto cpci = init<VkComputePipelineCreateInfo>(VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO);
        cpci.stage = init<VkPipelineShaderStageCreateInfo>(VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO);
        cpci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
        cpci.stage.module = module_;
        cpci.stage.pName = "main";
        cpci.layout = layout_;
        check(vkCreateComputePipelines(d, VK_NULL_HANDLE, 1, &cpci, nullptr, &pipeline_), "vkCreateComputePipelines");
        std::vector<VkDescriptorPoolSize> ps;
        for (VkDescriptorType t : types_) {
            bool found = false;
            for (VkDescriptorPoolSize& p : ps)
                if (p.type == t) ++p.descriptorCount, found = true;
            if (!found) ps.push_back(VkDescriptorPoolSize{t, 1});
        }
        auto dpci = init<VkDescriptorPoolCreateInfo>(VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO);
        dpci.maxSets = 1;
        dpci.poolSizeCount = std::uint32_t(ps.size());
        dpci.pPoolSizes = ps.data();
        check(vkCreateDescriptorPool(d, &dpci, nullptr, &descriptor_pool_), "vkCreateDescriptorPool");
        auto dsai = init<VkDescriptorSetAllocateInfo>(VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO);
        dsai.descriptorPool = descriptor_pool_;
        dsai.descriptorSetCount = 1;
        dsai.pSetLayouts = &set_layout_;
        check(vkAllocateDescriptorSets(d, &dsai, &set_), "vkAllocateDescriptorSets");
        auto cpi = init<VkCommandPoolCreateInfo>(VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO);
        cpi.queueFamilyIndex = dev_.queue_family();
        check(vkCreateCommandPool(d, &cpi, nullptr, &pool_), "vkCreateCommandPool");
        auto cbai = init<VkCommandBufferAllocateInfo>(VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO);
        cbai.commandPool = pool_;
        cbai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
        cbai.commandBufferCount = 1;
        check(vkAllocateCommandBuffers(d, &cbai, &cmd_), "vkAllocateCommandBuffers");
        auto fci = init<VkFenceCreateInfo>(VK_STRUCTURE_TYPE_FENCE_CREATE_INFO);
        check(vkCreateFence(d, &fci, nullptr, &fence_), "vkCreateFence");
    }
    void release() {
        VkDevice d = dev_.handle();
        if (fence_) vkDestroyFence(d, fence_, nullptr);
        if (pool_) vkDestroyCommandPool(d, pool_, nullptr);                          // frees cmd_
        if (descriptor_pool_) vkDestroyDescriptorPool(d, descriptor_pool_, nullptr); // frees set_
        if (pipeline_) vkDestroyPipeline(d, pipeline_, nullptr);
        if (layout_) vkDestroyPipelineLayout(d, layout_, nullptr);
        if (set_layout_) vkDestroyDescriptorSetLayout(d, set_layout_, nullptr);
        if (module_) vkDestroyShaderModule(d, module_, nullptr);
        fence_ = VK_NULL_HANDLE, pool_ = VK_NULL_HANDLE, descriptor_pool_ = VK_NULL_HANDLE, pipeline_ = VK_NULL_HANDLE;
        layout_ = VK_NULL_HANDLE, set_layout_ = VK_NULL_HANDLE, module_ = VK_NULL_HANDLE;
    }
    Device& dev_;
    std::vector<VkDescriptorType> types_;
    VkShaderModule module_ = VK_NULL_HANDLE;
    VkDescriptorSetLayout set_layout_ = VK_NULL_HANDLE;
    VkPipelineLayout layout_ = VK_NULL_HANDLE;
    VkPipeline pipeline_ = VK_NULL_HANDLE;
    VkDescriptorPool descriptor_pool_ = VK_NULL_HANDLE;
    VkDescriptorSet set_ = VK_NULL_HANDLE;
    VkCommandPool pool_ = VK_NULL_HANDLE;
    VkCommandBuffer cmd_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
};

} // namespace tprobe_vk
